"""Annealing steps against geometric passes: for each (hand, object) and step count, two batches of 32 restarts
(seeds 0 and 1) and how many pass the keep rule, with the CPU seconds (one torch thread, this process).

    GMPP_ASSETS=DATA python benchmarks/bench_synthesis_steps.py ezgripper,shadowhand contactdb+apple,ycb+mustard_bottle \
        '[{"iterations": 200}, {"iterations": 400}]' | tee -a docs/benchmarks/synthesis_steps.txt
"""

import sys, time, json
import torch

torch.set_num_threads(1)
from pathlib import Path
from gmpp_data.hands import load_hand
from gmpp_data.objects import load_object
from gmpp_data.objects.sdf import object_sdf
from gmpp_data.synthesis.energy import hand_geometry
from gmpp_data.synthesis.optimizer import optimise, SynthesisConfig
from gmpp_data.synthesis.pipeline import KeepRule
import os

A = Path(os.environ["GMPP_ASSETS"])
rule = KeepRule()
hands = sys.argv[1].split(",")
objs = sys.argv[2].split(",")
variants = json.loads(sys.argv[3])
for hn in hands:
    h = load_hand(hn, A)
    g = hand_geometry(h)
    for on in objs:
        o = load_object(on, A)
        sdf = object_sdf(o)
        for v in variants:
            cfg = SynthesisConfig(**v)
            t = time.process_time()
            passed = tried = 0
            for seed in range(2):
                r = optimise(g, sdf, o.mesh, cfg, seed=seed)
                e = r.energies
                good = (
                    (e["contact_distance"] <= rule.contact_distance)
                    & (e["depth"] <= rule.penetration)
                    & (e["spen"] <= rule.self_penetration)
                    & (e["joints"] <= 1e-6)
                )
                passed += int(good.sum())
                tried += len(good)
            dt = time.process_time() - t
            print(hn, on, v, f"pass {passed}/{tried}", f"cpu {dt:.1f}s", f"cpu/pass {dt / max(passed, 1):.2f}", flush=True)
