"""core.skeleton.calibrate: the key triangle's pose (eqs 6-9 seeded by P3P) and eqs 10-11."""

import numpy as np
import pytest

from core.skeleton.calibrate import (calibrate_first_frame, key_triangle_model, newton_line_pose,
                            rotation_from_vector, triangle_from_previous)
from core.skeleton.camera import project
from core.errors import VidmocapError

FOCAL = 900.0
PP = np.array([479.5, 269.5])
MODEL = key_triangle_model(0.24, 0.24, 0.35)


def _facing_pose(yaw_deg, tilt_deg, distance):
    """A body facing the camera turned by yaw about its up and tipped by tilt towards it."""
    facing = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    yaw = rotation_from_vector([0.0, 0.0, np.radians(yaw_deg)])
    tilt = rotation_from_vector([np.radians(tilt_deg), 0.0, 0.0])
    return facing @ tilt @ yaw, np.array([0.2, -0.3, distance])


def _angle_deg(a, b):
    return np.degrees(np.arccos(np.clip((np.trace(a.T @ b) - 1.0) / 2.0, -1.0, 1.0)))


@pytest.mark.parametrize("yaw", [0.0, 35.0, -60.0, 150.0])
def test_first_frame_pose_is_recovered(yaw):
    rotation, translation = _facing_pose(yaw, 5.0, 4.0)
    xy = project(MODEL @ rotation.T + translation, FOCAL, PP)
    poses = calibrate_first_frame(xy, MODEL, FOCAL, PP)
    # the most upright closed-form solution, refined by Newton, is the true pose
    found_rotation, found_translation = poses[0]
    assert _angle_deg(found_rotation, rotation) < 0.5
    assert np.linalg.norm(found_translation - translation) < 0.01


def test_newton_on_lines_converges_from_a_rough_seed(rng):
    rotation, translation = _facing_pose(20.0, 0.0, 3.0)
    xy = project(MODEL @ rotation.T + translation, FOCAL, PP)
    seed_rotation = rotation @ rotation_from_vector(rng.normal(0.0, 0.05, 3))
    seed_translation = translation * np.array([1.05, 0.95, 1.1])
    found_rotation, found_translation = newton_line_pose(xy, MODEL, FOCAL, PP, seed_rotation,
                                                         seed_translation)
    assert _angle_deg(found_rotation, rotation) < 1e-3
    assert np.linalg.norm(found_translation - translation) < 1e-5


def test_eqs_10_11_follow_the_triangle_to_the_next_frame():
    first = MODEL @ _facing_pose(10.0, 0.0, 4.0)[0].T + np.array([0.0, 0.0, 4.0])
    rotation, _t = _facing_pose(14.0, 2.0, 4.0)
    second = MODEL @ rotation.T + np.array([0.03, 0.01, 4.05])
    rays = np.concatenate([(project(second, FOCAL, PP) - PP) / FOCAL, np.ones((3, 1))], axis=1)
    sides = np.array([np.linalg.norm(MODEL[a] - MODEL[b]) for a, b in ((0, 1), (2, 0), (2, 1))])
    points, error = triangle_from_previous(rays, first, sides)
    assert error < 1e-9
    assert np.abs(points - second).max() < 1e-6


@pytest.mark.parametrize("xy, words", [
    (np.array([[100.0, 100.0], [200.0, 100.0], [150.0, 100.5]]), "collinear"),
    (np.array([[100.0, 100.0], [100.5, 100.0], [100.2, 100.4]]), "zero size"),
])
def test_degenerate_key_triangle_is_one_line_error(xy, words):
    with pytest.raises(VidmocapError, match=words) as err:
        calibrate_first_frame(xy, MODEL, FOCAL, PP)
    assert "\n" not in str(err.value)
