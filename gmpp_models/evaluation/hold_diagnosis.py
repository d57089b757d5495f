"""Why does a held grasp need the object's damping? Per-step measurements of a few dataset grasps.

    python -m gmpp_models.evaluation.hold_diagnosis --assets DATA --out docs/results/discrimination/diagnosis.md

For each hand (its dataset grasps as docs/results/discrimination/discrimination.json records them, on the training
objects contactdb cube_medium, cylinder_large, mouse) and each protocol variant, the grasp test runs as
`simulate_grasp` runs it, in a scene that measures after every step:
- the hand-object normal contact forces (sum of pybullet's getContactPoints normal forces),
- the closing joints' drive torques against their caps (getJointState's applied motor torque, or the applied
  torque under ``controller.grip: torque``), and their distance to their drive targets,
- the object's displacement from its start.
The report gives their values at the end of the closing phase and 0.5 s into the test phase, and the verdict.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from gmpp_data.paths import atomic_write
from gmpp_data.simulation.bullet_scene import BulletScene, p

OBJECTS = ("contactdb+cube_medium", "contactdb+cylinder_large", "contactdb+mouse")
SOURCES = {
    "ezgripper": "gmpp_data/realhand_data/MultiDex/ezgripper",
    "barrett": "docs/results/discrimination/grasps/barrett.pt",
    "shadowhand": "docs/results/discrimination/grasps/shadowhand.pt",
}
VARIANTS = (
    ("gendexgrasp", "gendexgrasp", {}),
    ("gendexgrasp, no object damping", "gendexgrasp", {"object.linear_damping": 0.0, "object.angular_damping": 0.0}),
    ("gendexgrasp, 200 solver iterations", "gendexgrasp", {"physics.solver_iterations": 200}),
    ("strict v1 (position drives, no armature)", "strict", {"physics.solver_iterations": 10, "hand.armature": 0.0, "controller.grip": "position"}),
    ("strict v2 (armature 0.01 kg m^2)", "strict", {"physics.solver_iterations": 10, "hand.armature": 0.01}),
    (
        "strict v2 + torque grip 0.5 N m",
        "strict",
        {"physics.solver_iterations": 10, "hand.armature": 0.01, "controller.grip": "torque", "controller.grip_torque": 0.5},
    ),
    ("strict v3 (the preset: 100 solver iterations, armature 0.01)", "strict", {}),
)


class MeasuringScene(BulletScene):
    """A BulletScene that records contact forces, closing-joint torques and target errors, and the object's position
    after every step."""

    def start_log(self, moved: np.ndarray) -> None:
        self.moved = np.asarray(moved, dtype=bool)
        self.log: list[dict] = []

    def step(self, force=None) -> None:
        super().step(force)
        c = self.client
        contacts = p.getContactPoints(self.hand_body, self.object_body, physicsClientId=c)
        n = len(self.root_joints)
        if self._grip is not None:
            torque = np.where(self._grip != 0.0, self._grip, self.drive_torques()[n:])
        else:
            torque = self.drive_torques()[n:]
        caps = np.asarray(self._effort[n:], dtype=np.float64)
        error = self._targets[n:] - self.joint_positions()
        self.log.append(
            {
                "normal": float(sum(cp[9] for cp in contacts)),
                "contacts": len(contacts),
                "torque_fraction": float(np.mean(np.abs(torque[self.moved]) / caps[self.moved])) if self.moved.any() else float("nan"),
                "torque_nm": float(np.mean(np.abs(torque[self.moved]))) if self.moved.any() else float("nan"),
                "error": float(np.mean(np.abs(error[self.moved]))) if self.moved.any() else float("nan"),
                "position": self.object_pose()[0],
            }
        )


def measure(hand_name: str, source: str, protocol, assets: Path, count: int) -> list[dict]:
    """One row per grasp: the closing-end and test-phase measurements and the verdict."""
    from gmpp_data.simulation.metrics import ObjectInterior
    from gmpp_data.simulation.runner import RunSettings, grasp_seed, load_hand_files, load_object_files, simulate_grasp
    from gmpp_models.evaluation.discrimination import select_dataset

    settings = RunSettings(protocol, assets, 0)
    q_list, names, _ = select_dataset(Path(source), hand_name, OBJECTS, count, 0)
    hand, hand_files = load_hand_files(hand_name, settings)
    rows = []
    scene = MeasuringScene()
    original_drive = scene.drive

    def drive(targets):  # the runner calls drive once with the closing targets: start the log there
        original_drive(targets)
        joints = np.asarray(targets[len(scene.root_joints) :])
        scene.start_log(np.abs(joints - scene.joint_positions()) > 1e-9)

    scene.drive = drive
    try:
        for i, (q, name) in enumerate(zip(q_list, names)):
            asset, object_files = load_object_files(name, settings)
            interior = ObjectInterior(asset.mesh, object_files.pieces())
            record = simulate_grasp(scene, protocol, np.asarray(q), hand, hand_files, asset, object_files, interior, grasp_seed(0, i))
            closing = protocol.steps(protocol.controller.duration)
            log = scene.log
            start = log[0]["position"]
            end_close, test = log[closing - 1], log[min(len(log) - 1, closing - 1 + protocol.steps(0.5))]
            rows.append(
                {
                    "object": name,
                    "success": record["success"],
                    "mass": scene.object_mass,
                    "close": {k: end_close[k] for k in ("normal", "contacts", "torque_fraction", "torque_nm", "error")},
                    "close_shift_mm": 1000 * float(np.linalg.norm(end_close["position"] - start)),
                    "test_normal": test["normal"],
                    "test_shift_mm": 1000 * float(np.linalg.norm(test["position"] - end_close["position"])),
                    "max_window_mm": None if record["max_window_distance"] is None else 1000 * record["max_window_distance"],
                }
            )
    finally:
        scene.close()
    return rows


def report(assets: Path, count: int) -> str:
    from gmpp_data.simulation import load_protocol

    started = time.time()
    lines = [
        "# Why the held grasp needed the object's damping: measured",
        "",
        "Written by `python -m gmpp_models.evaluation.hold_diagnosis` (gmpp_models/evaluation/hold_diagnosis.py); do not edit by hand.",
        f"{count} dataset grasps per hand on the training objects ({', '.join(OBJECTS)}), seed 0, picked as the discrimination report picks them.",
        "Per grasp, at the end of the closing phase: the sum of the hand-object normal contact forces (N), the closing joints' mean drive "
        "torque in N m and as a fraction of its cap (getJointState's applied motor torque; the applied torque under a torque grip), their mean "
        "distance to the drive target (rad), the object's shift during the closing (mm); 0.5 s into the test phase: the normal force and the "
        "object's shift since the closing ended (mm); the largest push-window displacement (mm) and the verdict.",
        "",
    ]
    for hand, source in SOURCES.items():
        lines += [
            f"## {hand}",
            "",
            f"Grasps: `{source}`.",
            "",
            "| variant | object | mass kg | closing: normal N / torque N m (/cap) / target error rad / shift mm | test 0.5 s: normal N / shift mm | max window mm | success |",
            "|---|---|---|---|---|---|---|",
        ]
        summary = []
        for label, preset, overrides in VARIANTS:
            protocol = load_protocol(preset, overrides)
            measured = measure(hand, source, protocol, assets, count)
            summary.append(
                (
                    label,
                    np.mean([r["close"]["torque_fraction"] for r in measured]),
                    np.mean([r["close"]["torque_nm"] for r in measured]),
                    np.mean([r["close"]["normal"] for r in measured]),
                    np.mean([r["test_normal"] for r in measured]),
                    sum(r["success"] for r in measured),
                    len(measured),
                )
            )
            for row in measured:
                c = row["close"]
                window = "-" if row["max_window_mm"] is None else f"{row['max_window_mm']:.1f}"
                lines.append(
                    f"| {label} | {row['object'].split('+')[-1]} | {row['mass']:.3f} | {c['normal']:.2f} / {c['torque_nm']:.3f} ({c['torque_fraction']:.2f}) / "
                    f"{c['error']:.2f} / {row['close_shift_mm']:.1f} | {row['test_normal']:.2f} / {row['test_shift_mm']:.1f} | {window} | "
                    f"{'yes' if row['success'] else 'no'} |"
                )
        lines += [
            "",
            "Means over the grasps:",
            "",
            "| variant | closing torque/cap | closing torque N m | closing normal N | test normal N | success |",
            "|---|---|---|---|---|---|",
        ]
        lines += [f"| {label} | {t:.2f} | {nm:.3f} | {n:.2f} | {m:.2f} | {k}/{total} |" for label, t, nm, n, m, k, total in summary]
        lines.append("")
    lines.append(f"Run time {time.time() - started:.0f} s.")
    return "\n".join(lines) + "\n"


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--assets", type=Path, required=True, help="GenDexGrasp-layout data folder")
    parser.add_argument("--out", type=Path, default=Path("docs/results/discrimination/diagnosis.md"))
    parser.add_argument("--count", type=int, default=3, help="dataset grasps per hand")
    args = parser.parse_args(argv)
    atomic_write(args.out, report(args.assets, args.count).encode())
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
