"""Cold-cache collision pieces of the five MultiDex hands (gendexgrasp protocol: CoACD, threshold 0.1, <= 8
pieces, the hull where it is within 3 mm): today's build against the new one, in this one process, each
measurement from an empty cache (a fresh GMPP_CACHE). Writes docs/benchmarks/collision.md.

    GMPP_ASSETS=.../gendexgrasp/data python benchmarks/bench_collision.py [--hands ezgripper,barrett] [--workers 2]
        [--repeats 3] [--baseline-repeats 1]

today : the loop `build_hand_urdf` ran before: every link with a collision in URDF order, in this process,
        `convex_pieces` with CoACD's defaults (preprocess resolution 50, 150 tree-search iterations); a link
        whose mesh an earlier link already had finds its pieces in the (fresh) disk cache, as it did.
new   : `build_hand_urdf(hand, settings, workers=W)`: each distinct mesh once, CoACD with `LINK_COACD`, over W
        processes, plus writing the URDF and its pieces.
Both sets of pieces are then measured against the link meshes (`pieces_distances`): the mesh surface outside
the pieces (uncovered) and the pieces' reach beyond the mesh (excess), so a faster build that made the geometry
worse would show.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from lxml import etree

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from report import DOCS, conditions  # noqa: E402 (benchmarks/report.py)
from gmpp_data.hands import load_hand  # noqa: E402
from gmpp_data.objects import mesh_sha256  # noqa: E402
from gmpp_data.simulation import build_hand_urdf, load_protocol  # noqa: E402
from gmpp_data.simulation.collision import LINK_COACD, convex_pieces, hull_gap, link_pieces, pieces_distances  # noqa: E402

HANDS = ("ezgripper", "barrett", "robotiq_3finger", "allegro", "shadowhand")


def collided_meshes(hand, settings) -> dict:
    """{link: visual mesh} of the links whose URDF collision becomes convex pieces, in URDF order (as
    build_hand_urdf picks them)."""
    tree = etree.fromstring(hand.urdf_text.encode())
    return {
        link.get("name"): hand.link_meshes[link.get("name")]
        for link in tree.findall("link")
        if link.findall("collision") and hand.link_meshes.get(link.get("name")) is not None
    }


def fresh_cache() -> None:
    os.environ["GMPP_CACHE"] = tempfile.mkdtemp(prefix="gmpp-bench-collision-")


def today(meshes: dict, settings) -> tuple[float, float, dict, dict]:
    """(wall s, CPU s, {link: pieces}, {link: s}) of the old serial loop, from a fresh cache."""
    fresh_cache()
    pieces, seconds = {}, {}
    start, cpu = time.perf_counter(), time.process_time()
    for link, mesh in meshes.items():
        clock = time.perf_counter()
        pieces[link] = convex_pieces(
            mesh, settings.collision, settings.coacd_threshold, settings.coacd_max_pieces, settings.hull_tolerance, settings.max_hull_vertices
        )
        seconds[link] = time.perf_counter() - clock
    return time.perf_counter() - start, time.process_time() - cpu, pieces, seconds


def new(hand, meshes: dict, settings, workers: int) -> tuple[float, float, dict, dict]:
    """(wall s and CPU s of this process for build_hand_urdf from a fresh cache, {link: pieces} read back from
    that cache, {link: s from the previous link's report}: a mesh's time where workers = 1)."""
    fresh_cache()
    seconds, last = {}, [time.perf_counter()]

    def on_link(link: str, done: int, total: int) -> None:
        seconds[link], last[0] = time.perf_counter() - last[0], time.perf_counter()

    start, cpu = time.perf_counter(), time.process_time()
    build_hand_urdf(hand, settings, workers=workers, on_link=on_link)
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    pieces = link_pieces(
        meshes, settings.collision, settings.coacd_threshold, settings.coacd_max_pieces, settings.hull_tolerance, settings.max_hull_vertices
    )  # cache hits now
    return wall, cpu, pieces, seconds


def quality(mesh, pieces) -> tuple[float, float, float]:
    """(uncovered max, excess p99, excess max) in mm."""
    uncovered, excess = pieces_distances(mesh, pieces)
    return 1000 * float(uncovered.max()), 1000 * float(np.percentile(excess, 99)), 1000 * float(excess.max())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--assets", default=os.environ.get("GMPP_ASSETS"))
    parser.add_argument("--hands", default=",".join(HANDS))
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=3, help="cold builds the new way, per hand")
    parser.add_argument("--baseline-repeats", type=int, default=1, help="cold builds today's way (minutes each)")
    parser.add_argument("--out", type=Path, default=DOCS / "collision.md")
    args = parser.parse_args()
    if not args.assets:
        parser.error("give --assets or set GMPP_ASSETS (the GenDexGrasp data folder)")
    settings = load_protocol("gendexgrasp").hand
    load_at_start = ", ".join(f"{v:.2f}" for v in os.getloadavg())
    summary, details = [], []
    for name in args.hands.split(","):
        hand = load_hand(name, args.assets)
        meshes = collided_meshes(hand, settings)
        distinct = {}
        for link, mesh in meshes.items():
            distinct.setdefault(mesh_sha256(mesh), []).append(link)
        concave = {digest: links for digest, links in distinct.items() if hull_gap(meshes[links[0]]) > settings.hull_tolerance}
        old_runs = [today(meshes, settings) for _ in range(args.baseline_repeats)]
        serial = new(hand, meshes, settings, 1)
        new_runs = [new(hand, meshes, settings, args.workers) for _ in range(args.repeats)]
        old_wall = [run[0] for run in old_runs]
        new_wall = [run[0] for run in new_runs]
        old_pieces, new_pieces = old_runs[0][2], serial[2]
        assert all(len(run[2][link]) == len(new_pieces[link]) for run in new_runs for link in meshes)
        worst = {"old": [0.0, 0.0], "new": [0.0, 0.0]}  # uncovered max, excess p99 over the hand's CoACD links
        for digest, links in concave.items():
            link, mesh = links[0], meshes[links[0]]
            old_q, new_q = quality(mesh, old_pieces[link]), quality(mesh, new_pieces[link])
            for label, q in (("old", old_q), ("new", new_q)):
                worst[label] = [max(worst[label][0], q[0]), max(worst[label][1], q[1])]
            details.append(
                [
                    name,
                    ", ".join(links),
                    str(len(mesh.faces)),
                    f"{old_runs[0][3][link]:.1f}",
                    f"{serial[3][link]:.1f}",
                    f"{len(old_pieces[link])} / {len(new_pieces[link])}",
                    f"{old_q[0]:.2f} / {new_q[0]:.2f}",
                    f"{old_q[1]:.2f} / {new_q[1]:.2f}",
                    f"{old_q[2]:.2f} / {new_q[2]:.2f}",
                ]
            )
            print(" | ".join(details[-1]), flush=True)
        ratio = statistics.median(old_wall) / statistics.median(new_wall)
        summary.append(
            [
                name,
                str(len(meshes)),
                str(len(distinct)),
                str(len(concave)),
                " ".join(f"{t:.1f}" for t in old_wall),
                f"{old_runs[0][1]:.0f}",
                f"{serial[0]:.1f}",
                f"{serial[1]:.0f}",
                " ".join(f"{t:.1f}" for t in new_wall),
                f"{statistics.median(new_wall):.1f}",
                f"**{ratio:.1f}x**",
                f"{worst['old'][0]:.2f} / {worst['new'][0]:.2f}",
                f"{worst['old'][1]:.2f} / {worst['new'][1]:.2f}",
            ]
        )
        print(" | ".join(summary[-1]), flush=True)
    header = [
        "hand",
        "links with collision",
        "distinct meshes",
        "CoACD meshes",
        "today (s)",
        "today CPU (s)",
        "new, 1 worker (s)",
        "new, 1 worker CPU (s)",
        f"new, {args.workers} workers (s)",
        "new median (s)",
        "ratio",
        "uncovered max (mm), today / new",
        "excess p99 (mm), today / new",
    ]
    detail_header = [
        "hand",
        "links (one mesh)",
        "faces",
        "today (s)",
        "new, 1 worker (s)",
        "pieces, today / new",
        "uncovered max (mm)",
        "excess p99 (mm)",
        "excess max (mm)",
    ]
    coacd = importlib.metadata.version("coacd")
    lines = [
        "# `benchmarks/bench_collision.py`",
        "",
        f"Measured {conditions()}; load average {load_at_start} at the start.",
        "",
        f"Cold-cache collision pieces of each MultiDex hand under the gendexgrasp protocol (CoACD {coacd}, threshold "
        f"{settings.coacd_threshold}, <= {settings.coacd_max_pieces} pieces, the hull where it is within "
        f"{1000 * settings.hull_tolerance:g} mm, {settings.max_hull_vertices} vertices per piece), every build from an "
        f"empty cache, all in one process. **today**: the serial loop `build_hand_urdf` ran before, CoACD with its "
        f"defaults (preprocess resolution 50, 150 tree-search iterations), {args.baseline_repeats} repeat(s) (a "
        f"today build takes minutes). **new**: `build_hand_urdf(..., workers={args.workers})`, each distinct mesh "
        f"once, CoACD with {LINK_COACD}, {args.repeats} repeats; its first build includes starting the worker "
        f"processes' fork server; one more cold build with 1 worker gives the new way's CPU seconds (CoACD runs in this "
        f"process then) and its time per mesh. Ratio = median today / median new with {args.workers} workers (wall "
        f"seconds). On an idle machine a build's wall time is about its CPU seconds (today) or its CPU seconds / "
        f"{args.workers} (new), or the slowest mesh if that is longer.",
        "",
        "| " + " | ".join(header) + " |",
        "|" + "---|" * len(header),
        *("| " + " | ".join(row) + " |" for row in summary),
        "",
        "Per distinct CoACD mesh (links whose hull is within tolerance get the hull either way): the mesh surface "
        "outside the pieces (uncovered) and the pieces' reach beyond the mesh surface (excess: 99th percentile and "
        "largest), from 20000 seeded samples each (`collision.pieces_distances`), today / new.",
        "",
        "| " + " | ".join(detail_header) + " |",
        "|" + "---|" * len(detail_header),
        *("| " + " | ".join(row) + " |" for row in details),
        "",
        "The machine's cores were shared with other work during the measurement (a long-running niced background "
        "job, other developers' tests: see the load averages), so every build ran slower than on an idle machine; "
        "today's and the new builds of a hand ran one after the other in the same process.",
    ]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
