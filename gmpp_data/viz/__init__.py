"""rerun views of gmpp's files: a dataset's grasps, simulation results, MultiDex grasp files (docs/viewer.md).

    from gmpp_data.viz import dataset_scene, choose_output, show, save_recording
    scene = dataset_scene("data.h5", hand="shadowhand", object_="contactdb+apple")   # read and checked
    save_recording(scene, "apple.rrd")                                                # or show(scene, choose_output())

Modules, one concern each:
- dataset_view, results_view, grasps_view: what each file shows (entity layout in each docstring), its blueprint,
  and one logging function per stream;
- log_helpers: colours, meshes, poses, posed hands on objects over a timeline, starting cameras, plot axes;
- output: the native viewer, the web viewer on 127.0.0.1, .rrd files, rerun analytics off;
- browser: screenshots of the web viewer in headless Chromium (docs, tests).
"""

from gmpp_data.viz.dataset_view import dataset_scene, read_pair
from gmpp_data.viz.grasps_view import grasps_scene, read_grasps
from gmpp_data.viz.output import (
    Output,
    Scene,
    choose_output,
    has_display,
    save_recording,
    serve_web,
    show,
    spawn_viewer,
    viewer_environment,
)
from gmpp_data.viz.results_view import read_results, results_scene

__all__ = [
    "Output",
    "Scene",
    "choose_output",
    "dataset_scene",
    "grasps_scene",
    "has_display",
    "read_grasps",
    "read_pair",
    "read_results",
    "results_scene",
    "save_recording",
    "serve_web",
    "show",
    "spawn_viewer",
    "viewer_environment",
]
