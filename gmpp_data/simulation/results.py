"""The results file of a simulation run (JSON) and its optional trajectory file (HDF5); formats in
docs/simulation.md.

Published success rates for the same method differ by more than 10 points between evaluators, so a results
file says exactly what produced it: the protocol (name, version, every parameter), the seed, the counts, the
package versions and the sha256 of every input (the grasp file, hand URDFs and meshes, object meshes, the
generated simulation URDFs). Everything except the ``run`` section (timestamps, durations, worker count, host)
is a function of the inputs and the seed: the same run gives the same bytes.

Both files are written atomically at the end of a run, so an interrupted or failed run leaves no file that
looks complete.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

from gmpp_data.versions import package_versions
from gmpp_data.paths import atomic_path, atomic_write, sha256_file
from gmpp_data.simulation.metrics import diversity, success_rates

RESULTS_FORMAT = "gmpp-simulation-results"
RESULTS_VERSION = 1
TRAJECTORY_FORMAT = "gmpp-simulation-trajectories"
TRAJECTORY_VERSION = 1


def hand_inputs(hand, files) -> dict:
    """Provenance of one hand: its source URDF, normalised text, meshes and generated simulation URDF."""
    from gmpp_data.hands.catalog import hand_record

    source = hand.urdf_path
    return {
        "urdf": str(source) if source is not None else None,
        "urdf_sha256": sha256_file(source) if source is not None and Path(source).is_file() else None,
        "normalised_urdf_sha256": hashlib.sha256(hand.urdf_text.encode()).hexdigest(),
        "meshes": dict(sorted(files.mesh_sha256.items())),
        "simulation_urdf_sha256": files.urdf_sha256,
        "root": files.root,
        "collision": files.collision,
        "collision_pieces": int(sum(files.pieces.values())),
        "mass": float(sum(files.masses.values())),
        "dof": hand.dof,
        "reference": hand_record(hand),  # for a hand given by URDF path: where later commands find it
    }


def object_inputs(asset, files) -> dict:
    """Provenance and physical numbers of one object."""
    return {
        "source": str(asset.source) if asset.source is not None else None,
        "sha256": asset.sha256,
        "simulation_urdf_sha256": files.urdf_sha256,
        "mass": files.mass,
        "mesh_volume": files.mesh_volume,
        "volume_source": files.volume_source,
        "watertight": files.watertight,
        "pieces": files.n_pieces,
        "pieces_volume": files.pieces_volume,
    }


def build_results(protocol, records: list[dict], q_of: dict[int, np.ndarray], inputs: dict, seed: int, run: dict) -> dict:
    """The results document (module docstring). `records` are `simulate_grasp` records with index, hand and
    object; `q_of` maps a record index to its input q (for diversity)."""
    rates, counts = success_rates(records)
    penetration = [r["penetration"]["depth"] for r in records if "penetration" in r]
    return {
        "format": RESULTS_FORMAT,
        "format_version": RESULTS_VERSION,
        "protocol": {
            "name": protocol.name,
            "version": protocol.version,
            "source": protocol.source,
            "sha256": protocol.sha256,
            "parameters": protocol.to_dict(),
            "derived": protocol.derived(),
        },
        "seed": int(seed),
        "versions": package_versions(),
        "inputs": inputs,
        "counts": {**counts, "penetrating": sum(bool(r.get("penetration", {}).get("flagged")) for r in records)},
        "success_rate": rates,
        "diversity": diversity(records, q_of),
        "penetration": {
            "threshold": protocol.penetration.threshold,
            "flagged": sum(bool(r.get("penetration", {}).get("flagged")) for r in records),
            "max_depth": max(penetration) if penetration else None,
            "mean_depth": float(np.mean(penetration)) if penetration else None,
        },
        "grasps": [{k: v for k, v in r.items() if not k.startswith("_")} for r in records],
        "run": run,
    }


def write_results(path: Path, results: dict) -> None:
    """Write the results JSON atomically (creating the folder)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(path, (json.dumps(results, indent=1, allow_nan=False) + "\n").encode())


def trajectory_path(results_path: Path) -> Path:
    """``results.json`` -> ``results.trajectories.h5``."""
    results_path = Path(results_path)
    return results_path.with_name(results_path.stem + ".trajectories.h5")


def write_trajectories(path: Path, records: list[dict], hands: dict, protocol, record_every: int, results_name: str = "") -> None:
    """HDF5 trajectories of every record that carries one (layout: docs/simulation.md), atomically.

    hands : {hand name: Hand} for the link names.
    """
    import h5py

    def write(target: str) -> None:
        with h5py.File(target, "w") as h5:
            h5.attrs.update(
                {
                    "format": TRAJECTORY_FORMAT,
                    "format_version": TRAJECTORY_VERSION,
                    "results": results_name,
                    "protocol": protocol.name,
                    "protocol_version": protocol.version,
                    "time_step": protocol.physics.time_step,
                    "record_every": record_every,
                    "pose": "position xyz (m) + quaternion xyzw, in the object's initial frame",
                    "phases": json.dumps(["closing"] + [f"push {d}" for d in protocol.push.directions]),
                }
            )
            for name, hand in sorted(hands.items()):
                group = h5.create_group(f"hands/{name}")
                group.create_dataset("link_names", data=np.array(hand.link_names, dtype=h5py.string_dtype()))
            for record in records:
                trajectory = record.get("_trajectory")
                if trajectory is None:
                    continue
                group = h5.create_group(f"grasps/{record['index']:06d}")
                group.attrs.update({"index": record["index"], "hand": record["hand"], "object": record["object"], "success": bool(record["success"])})
                for key, array in trajectory.as_arrays().items():
                    group.create_dataset(key, data=array, compression="gzip" if array.size > 1024 else None)

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:  # h5py wants a file name
        write(str(tmp))
