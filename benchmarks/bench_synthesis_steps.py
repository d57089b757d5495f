"""Annealing steps against geometric passes: for each (hand, object) and step count, two batches of 32 restarts
(seeds 0 and 1) and how many pass the keep rule, with the CPU seconds (one torch thread, this process).

    python benchmarks/bench_synthesis_steps.py --assets DATA ezgripper,shadowhand contactdb+apple,ycb+mustard_bottle \
        '[{"iterations": 200}, {"iterations": 400}]' | tee -a docs/benchmarks/synthesis_steps.txt
"""

import argparse
import json
import os
import time
from pathlib import Path

import torch

from gmpp_data.hands import load_hand
from gmpp_data.objects import load_object
from gmpp_data.objects.sdf import object_sdf
from gmpp_data.synthesis.energy import hand_geometry
from gmpp_data.synthesis.optimizer import SynthesisConfig, optimise
from gmpp_data.synthesis.pipeline import KeepRule


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("hands", help="comma-separated hand names")
    parser.add_argument("objects", help="comma-separated object names")
    parser.add_argument("variants", help="JSON list of SynthesisConfig overrides, e.g. '[{\"iterations\": 200}]'")
    parser.add_argument("--assets", default=os.environ.get("GMPP_ASSETS"), type=Path, help="GenDexGrasp data folder (default: $GMPP_ASSETS)")
    args = parser.parse_args()
    if args.assets is None:
        parser.error("pass --assets DATA or set GMPP_ASSETS")
    torch.set_num_threads(1)
    rule = KeepRule()
    for hand_name in args.hands.split(","):
        geometry = hand_geometry(load_hand(hand_name, args.assets))
        for object_name in args.objects.split(","):
            obj = load_object(object_name, args.assets)
            sdf = object_sdf(obj)
            for variant in json.loads(args.variants):
                config = SynthesisConfig(**variant)
                start = time.process_time()
                passed = tried = 0
                for seed in range(2):
                    e = optimise(geometry, sdf, obj.mesh, config, seed=seed).energies
                    good = (
                        (e["contact_distance"] <= rule.contact_distance)
                        & (e["depth"] <= rule.penetration)
                        & (e["spen"] <= rule.self_penetration)
                        & (e["joints"] <= 1e-6)
                    )
                    passed += int(good.sum())
                    tried += len(good)
                seconds = time.process_time() - start
                print(hand_name, object_name, variant, f"pass {passed}/{tried}", f"cpu {seconds:.1f}s", f"cpu/pass {seconds / max(passed, 1):.2f}", flush=True)


if __name__ == "__main__":
    main()
