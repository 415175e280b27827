"""Synthetic test data with known answers: procedural human motion, a camera, a renderer.

motion (core.sample.motion): walk_motion, run_motion, wave_motion -> (F, 16, 3) world joints,
metres. camera (core.sample.camera): look_at_camera, panning_cameras, world_to_camera, project,
camera_to_json.
renderer (core.sample.render): render_case writes a benchmark-format case folder
(clip.mp4 or frames/, markers.json, gt.json); render_frames yields the images.
"""

from .camera import (camera_to_json, look_at_camera, panning_cameras, project,
                        project_camera, world_to_camera)
from .motion import MOTIONS, forward_kinematics, run_motion, walk_motion, wave_motion
from .render import SyntheticCase, render_case, render_frames

__all__ = ["MOTIONS", "camera_to_json", "forward_kinematics", "look_at_camera", "panning_cameras",
           "project", "project_camera", "render_case", "render_frames", "run_motion",
           "SyntheticCase", "walk_motion", "wave_motion", "world_to_camera"]
