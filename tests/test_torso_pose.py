"""core.skeleton.torso_pose: the rigid torso's fit and its turn on a synthetic walk with a jumped point."""

import numpy as np
import pytest
from scipy.ndimage import gaussian_filter1d
from scipy.spatial.transform import Rotation

from core.skeleton.bone_lengths import table_lengths
from core.skeleton.camera import project as project_points
from core.skeleton.key_triangle import KEY_INDEX, body_axes, choose_key_triangles
from core.body import JOINT_INDEX
from core.sample import look_at_camera, project, walk_motion, world_to_camera
from core.errors import VidmocapError
from core.skeleton import torso_pose
from core.skeleton.torso_pose import choose_torso_poses, fit_torso_poses, torso_model

FOCAL = 900.0
SIZE = (960, 540)
CENTRE = np.array([479.5, 269.5])


def _angles_deg(axes, truth_axes):
    """Per-frame angle (F,) degrees between two (F, 3, 3) stacks of axes (rows)."""
    cosine = 0.5 * (np.einsum("fij,fij->f", axes, truth_axes) - 1.0)
    return np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0)))


def _axes_of(key):
    left, up = body_axes(key)
    return np.stack([left, up, np.cross(left, up)], axis=1)


def test_the_fit_recovers_an_exact_pose():
    model = torso_model(table_lengths(1.75))
    rotation = Rotation.from_euler("xyz", [100.0, 10.0, 30.0], degrees=True).as_matrix()
    translation = np.array([0.3, -0.1, 5.0])
    xy = project_points(model @ rotation.T + translation, FOCAL, CENTRE)
    start = Rotation.from_rotvec([0.1, -0.1, 0.05]).as_matrix() @ rotation
    fitted, shift, cost = fit_torso_poses(xy[None], np.ones((1, 7)), np.array([5.0]), model,
                                          FOCAL, CENTRE, start[None], translation[None] + 0.1)
    assert Rotation.from_matrix(fitted[0] @ rotation.T).magnitude() < 1e-6
    assert shift[0] == pytest.approx(translation, abs=1e-6)
    assert cost[0] < 1e-9


def test_a_jumped_shoulder_does_not_turn_the_torso(rng):
    """A walk at 45 degrees whose right shoulder's track jumps 14 px (0.4 of the 36 px shoulder
    line) up and out on frames 21-44 at confidence 0.9. Measured (angle to the true shoulders-
    chest axes on the jumped frames, median / max): the torso's 6.4 / 9.3 degrees (1.8 median
    over the clip), the key triangle's own choice 16.5 / 19.4."""
    frames = 60
    world = walk_motion(frames, fps=30.0, height_m=1.75, speed_mps=1.0, heading_deg=45.0, seed=3)
    camera = look_at_camera((0.0, -6.0, 1.3), (0.0, 0.0, 0.9), focal_px=FOCAL, image_size=SIZE)
    truth = world_to_camera(world, camera)
    xy = project(world, camera) + rng.normal(0.0, 0.5, (frames, 16, 2))
    confidence = np.ones((frames, 16))
    shoulder = JOINT_INDEX["shoulder_r"]
    xy[20:44, shoulder] += [-10.0, -10.0]
    confidence[20:44, shoulder] = 0.9
    lengths = table_lengths(1.75)
    torso = _angles_deg(choose_torso_poses(xy, confidence, FOCAL, CENTRE, lengths)[0],
                        _axes_of(truth[:, KEY_INDEX]))
    key = choose_key_triangles(xy, confidence, FOCAL, CENTRE, lengths,
                               frame_numbers=np.arange(1, frames + 1))
    triangle = _angles_deg(_axes_of(key), _axes_of(truth[:, KEY_INDEX]))
    assert np.median(torso[20:44]) < 10.0
    assert torso[20:44].max() < 15.0
    assert np.median(triangle[20:44]) > 2.0 * np.median(torso[20:44])


def test_the_torso_steadies_the_key_triangles_depth_under_slow_drift(rng):
    """A walk at 45 degrees, 6 m away, every track drifting slowly (seeded noise smoothed over
    5 frames, 1.5 px rms a coordinate, on a 36 px shoulder line), the lengths' spine and hips
    10 % longer than the walker's, so the rigid torso's own depth sits off the truth. The key
    triangle's chest depth against the truth, log(z / z_true) over the clip: from the triangle
    alone it drifts with the three points; with the torso's depth (its frame-to-frame changes,
    the triangle's level over RATIO_SIGMA_S) its mean size is lower and its swing (standard
    deviation) under 0.65 of the triangle's (0.2-0.6 measured over nine seeds)."""
    frames = 90
    world = walk_motion(frames, fps=30.0, height_m=1.75, speed_mps=1.0, heading_deg=45.0, seed=5)
    camera = look_at_camera((0.0, -6.0, 1.3), (0.0, 0.0, 0.9), focal_px=FOCAL, image_size=SIZE)
    truth = world_to_camera(world, camera)
    drift = gaussian_filter1d(rng.standard_normal((frames, 16, 2)), 5.0, axis=0)
    xy = project(world, camera) + 1.5 * drift / drift.std()
    confidence = np.ones((frames, 16))
    lengths = table_lengths(1.75)
    for bone in ("spine", "hip_l", "hip_r"):
        lengths[bone] *= 1.1
    numbers = np.arange(1, frames + 1)
    axes, chest_depth = choose_torso_poses(xy, confidence, FOCAL, CENTRE, lengths)
    alone = choose_key_triangles(xy, confidence, FOCAL, CENTRE, lengths, frame_numbers=numbers,
                                 torso_axes=axes)
    steadied = choose_key_triangles(xy, confidence, FOCAL, CENTRE, lengths,
                                    frame_numbers=numbers, torso_axes=axes,
                                    chest_depth=chest_depth)
    true_depth = truth[:, JOINT_INDEX["chest"], 2]
    error, swing = {}, {}
    for name, key in (("alone", alone), ("steadied", steadied)):
        log_error = np.log(key[:, 2, 2] / true_depth)
        error[name] = np.mean(np.abs(log_error))
        swing[name] = np.std(log_error)
    assert error["steadied"] < error["alone"]
    assert swing["steadied"] < 0.65 * swing["alone"]


def test_a_frame_without_a_planar_solution_starts_from_the_nearest_frames(monkeypatch):
    """A trunk seen end-on (bent over towards the camera) can leave a frame without any planar
    solution in front of the camera; that frame's candidates start from the nearest frame's
    and fit its own points, instead of stopping the solve. Frames 10-14 of a walk get no
    planar starts: their best candidates are the ones the frames' own starts give, within 1 mm
    and 0.5 degrees."""
    frames = 30
    world = walk_motion(frames, fps=30.0, height_m=1.75, speed_mps=1.0, heading_deg=20.0, seed=4)
    camera = look_at_camera((0.0, -6.0, 1.3), (0.0, 0.0, 0.9), focal_px=FOCAL, image_size=SIZE)
    xy = project(world, camera)
    confidence = np.ones((frames, 16))
    model = torso_model(table_lengths(1.75))
    own_r, own_t, _own_cost = torso_pose.frame_candidates(xy, confidence, model, FOCAL, CENTRE)
    planar = torso_pose.planar_starts
    blind = {tuple(np.round(xy[t, KEY_INDEX[0]], 6)) for t in range(10, 15)}

    def starts(xy_torso, *args):
        return [] if tuple(np.round(xy_torso[0], 6)) in blind else planar(xy_torso, *args)

    monkeypatch.setattr(torso_pose, "planar_starts", starts)
    rotations, translations, costs = torso_pose.frame_candidates(xy, confidence, model, FOCAL,
                                                                 CENTRE)
    assert np.isfinite(costs[:, 0]).all()
    for t in range(10, 15):
        assert np.linalg.norm(translations[t, 0] - own_t[t, 0]) < 0.001
        turn = Rotation.from_matrix(rotations[t, 0] @ own_r[t, 0].T).magnitude()
        assert np.degrees(turn) < 0.5
    monkeypatch.setattr(torso_pose, "planar_starts", lambda *args: [])
    with pytest.raises(VidmocapError, match="no frame has a torso pose"):
        torso_pose.frame_candidates(xy, confidence, model, FOCAL, CENTRE)
