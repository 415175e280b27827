"""core.skeleton.upright_focal: the focal length from a walking figure as a vertical reference."""

import numpy as np
import pytest

from core.io.formats import Tracks
from core.skeleton.solve import solve
from core.body import JOINT_INDEX
from core.sample import (look_at_camera, project, run_motion, walk_motion, wave_motion,
                            world_to_camera)
from core.skeleton.upright_focal import predict_heads, up_direction, upright_focal

SIZE = (960, 540)
CENTRE = np.array([479.5, 269.5])
HEIGHT_M = 1.75


def _clip(motion, *, seed, focal_px, eye_height_m, distance_m, frames=120, **keywords):
    """Tracks (1 px of seeded noise) of ``motion`` seen from eye_height_m, distance_m behind the
    path's middle, looking at its middle 0.9 m above the floor."""
    world = motion(frames, fps=30.0, height_m=HEIGHT_M, seed=seed, **keywords)
    centre = world[:, JOINT_INDEX["pelvis"]].mean(axis=0)
    camera = look_at_camera((centre[0], centre[1] - distance_m, eye_height_m),
                            (centre[0], centre[1], 0.9), focal_px=focal_px, image_size=SIZE)
    xy = project(world, camera) + np.random.default_rng(seed).normal(0.0, 1.0, (frames, 16, 2))
    return Tracks(SIZE, 30.0, np.arange(1, frames + 1), xy, np.ones((frames, 16))), camera


def _upright_focal(tracks):
    return upright_focal(tracks.xy, tracks.confidence, tracks.frames / tracks.fps, CENTRE, SIZE,
                         height_m=HEIGHT_M, focal_range=(0.4, 4.0))


def test_the_model_reprojects_a_vertical_segment_exactly():
    """With no lean, the head predicted from the true tilt, roll and height is the projection of
    the point straight above the foot (a camera 2.2 m up, 17 degrees down, 5 degrees of roll)."""
    camera = look_at_camera((0.3, -5.0, 2.2), (0.0, 0.0, 0.7), focal_px=850.0, image_size=SIZE)
    roll = np.radians(5.0)
    turn = np.array([[np.cos(roll), -np.sin(roll), 0.0], [np.sin(roll), np.cos(roll), 0.0],
                     [0.0, 0.0, 1.0]])
    camera["R_world_to_cam"] = turn @ camera["R_world_to_cam"]
    camera["t_world_to_cam"] = turn @ camera["t_world_to_cam"]
    feet = np.column_stack([np.linspace(-1.5, 1.5, 7), np.linspace(-1.0, 2.0, 7), np.full(7, 0.07)])
    heads = feet + [0.0, 0.0, 1.6]
    up = camera["R_world_to_cam"][:, 2]
    tilt = np.arcsin(-up[2])
    fitted_roll = np.arctan2(up[0], -up[1])
    assert up_direction(tilt, fitted_roll) == pytest.approx(up, abs=1e-12)
    height_above_feet = 2.2 - 0.07
    params = np.array([np.log(850.0), tilt, fitted_roll, np.log(1.6 / height_above_feet)])
    predicted = predict_heads(params, project(feet, camera), np.arange(7.0), CENTRE, lean=0.0,
                              figure_height_m=1.6)
    assert predicted == pytest.approx(project(heads, camera), abs=1e-6)
    assert world_to_camera(feet, camera)[:, 2].min() > 0


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_a_tilted_camera_is_recovered(seed):
    """Known answer: a walk diagonally away across the view (135 degrees, 1.1 m/s, 4 s), seen by
    an 800 px camera 2.5 m up and 5 m back (about 17 degrees down), 1 px of noise: within 10 %
    (measured on seeds 1-6: -3.2 % to +3.5 %), and the spread it reports under the refusal
    threshold."""
    tracks, _camera = _clip(walk_motion, seed=seed, focal_px=800.0, eye_height_m=2.5,
                            distance_m=5.0, heading_deg=135.0, speed_mps=1.1)
    focal, info = _upright_focal(tracks)
    assert info["refused"] is None
    assert focal == pytest.approx(800.0, rel=0.10)
    assert 10.0 < info["tilt_deg"] < 25.0
    assert info["speed_mps"] == pytest.approx(1.1, rel=0.15)
    assert info["log_spread"] < 0.12


def test_a_level_camera_is_refused():
    """The same walk seen by a level camera at 0.9 m (the vertical vanishing point at
    infinity): the cue cannot tell the focal and says so."""
    tracks, _camera = _clip(walk_motion, seed=1, focal_px=800.0, eye_height_m=0.9,
                            distance_m=5.0, heading_deg=135.0, speed_mps=1.1)
    focal, info = _upright_focal(tracks)
    assert focal is None
    assert "tilt" in info["refused"]


def test_a_figure_standing_still_is_refused():
    tracks, _camera = _clip(wave_motion, seed=1, focal_px=800.0, eye_height_m=2.5,
                            distance_m=4.0)
    focal, info = _upright_focal(tracks)
    assert focal is None
    assert "travel" in info["refused"]


def test_a_running_figure_is_refused():
    """A run (2.2 m/s): the head's lead is not a walker's, so the cue refuses (it came out 37 %
    long on this clip with a spread of 0.12 before the speed check)."""
    tracks, _camera = _clip(run_motion, seed=1, focal_px=800.0, eye_height_m=2.5,
                            distance_m=7.0, frames=90, heading_deg=135.0, speed_mps=2.2)
    focal, info = _upright_focal(tracks)
    assert focal is None
    assert "runs" in info["refused"]


def test_solve_reports_the_upright_estimate():
    tracks, _camera = _clip(walk_motion, seed=2, focal_px=800.0, eye_height_m=2.5,
                            distance_m=5.0, heading_deg=135.0, speed_mps=1.1)
    skeleton = solve(tracks, camera=None, height_m=HEIGHT_M)
    assert skeleton.extra["focal"]["source"] == "estimated (upright figure)"
    assert skeleton.focal_px == pytest.approx(800.0, rel=0.10)
    assert skeleton.extra["focal"]["upright"]["refused"] is None


def test_solve_falls_back_when_the_camera_is_level():
    """A level camera: the upright cue is refused (and says why) and the source names the
    method that gave the focal instead (the bone lengths, or the 50 mm fallback)."""
    tracks, _camera = _clip(walk_motion, seed=1, focal_px=800.0, eye_height_m=0.9,
                            distance_m=5.0, heading_deg=135.0, speed_mps=1.1)
    skeleton = solve(tracks, camera=None, height_m=HEIGHT_M)
    focal = skeleton.extra["focal"]
    assert focal["source"] in ("estimated (bone lengths)", "fallback (50 mm)")
    assert "tilt" in focal["upright"]["refused"]
