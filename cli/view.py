"""`gmpp view`: look at a dataset, simulation results or a MultiDex grasp file in rerun (docs/viewer.md).

Examples:
    gmpp view data.h5                                  # native viewer; without a display: data.rrd
    gmpp view data.h5 --hand shadowhand --object contactdb+apple
    gmpp view data.h5 --hand shadowhand --grasp 120 --save grasp120.rrd
    gmpp view results.json --web                       # web viewer on http://127.0.0.1:9090
    gmpp view grasps.pt --assets DATA --object contactdb+mug --headless
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from cli.common import claim_output, console, handles_errors
from gmpp_data.errors import GmppError

KINDS = {".h5": "dataset", ".hdf5": "dataset", ".json": "results", ".pt": "grasps"}


@handles_errors
def view(
    path: Path = typer.Argument(..., help="A gmpp dataset (.h5), simulation results (.json) or a MultiDex grasp file (.pt)."),
    assets: Optional[Path] = typer.Option(None, "--assets", help="GenDexGrasp-layout data folder, for the MultiDex hands and objects of .pt and .json files."),
    hand: Optional[str] = typer.Option(None, "--hand", help="Only this hand's grasps (dataset: default the first hand)."),
    object_: Optional[str] = typer.Option(None, "--object", help="Only grasps on this object (dataset: default the hand's first object)."),
    grasp: Optional[int] = typer.Option(
        None, "--grasp", help="Only this grasp (0 or more): its row in grasps/<hand> (.h5), record index (.pt) or results index (.json)."
    ),
    save: Optional[Path] = typer.Option(None, "--save", help="Write the recording to FILE.rrd (with --web: and serve it)."),
    web: bool = typer.Option(False, "--web", help="Serve the web viewer on 127.0.0.1 (only) instead of opening the native viewer."),
    port: Optional[int] = typer.Option(
        None, "--port", help="With --web: the web viewer's port (default 9090; its data on port + 1). Native viewer: its port (default 9876)."
    ),
    headless: bool = typer.Option(False, "--headless", help="Open no viewer: save to --save or <input stem>.rrd (the default without a display)."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace an existing --save file (without it an existing one is refused)."),
):
    """Show a dataset pair, simulation results or grasps in rerun: the native viewer, the web viewer, or an .rrd.

    Examples:

      gmpp view data.h5 --hand shadowhand --object contactdb+apple

      gmpp view results.json --web --port 9090

      gmpp view grasps.pt --assets DATA --save grasps.rrd
    """
    from gmpp_data.viz import (
        choose_output,
        dataset_scene,
        grasps_scene,
        results_scene,
        show,
    )

    kind = KINDS.get(path.suffix.lower())
    if kind is None:
        what = "a folder" if path.is_dir() else f"unknown file type '{path.suffix}'" if path.suffix else "no file extension"
        raise GmppError(f"{path}: {what} (gmpp view reads .h5 datasets, .json results, .pt grasp files)")
    if not path.is_file():
        raise GmppError(f"{path}: file not found")
    if grasp is not None and grasp < 0:
        raise GmppError(f"--grasp {grasp}: grasp indices start at 0")
    if save is not None and save.suffix == ".rrd":  # other names get choose_output's error
        claim_output(save, overwrite=overwrite)
    if kind == "dataset":
        if assets is not None:
            console.print("note: --assets is not needed for a dataset (it stores its meshes)", highlight=False)
        scene = dataset_scene(path, hand, object_, grasp)
    elif kind == "results":
        scene = results_scene(path, assets, hand, object_, grasp)
    else:
        scene = grasps_scene(path, assets, hand, object_, grasp)
    output = choose_output(save=save, web=web, headless=headless, port=port, default_save=scene.default_save)
    show(scene, output, echo=lambda text: console.print(text, highlight=False, soft_wrap=True, markup=False))
