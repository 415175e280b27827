"""benchmarks/model_cue.py: the model's left/right labelling matched to the true 2D, and its 3D
taken with the same labelling (known answers, no model run)."""

import numpy as np

from benchmarks.model_cue import LIMB, body_up, matched_labelling, model_joints_3d
from core.tracks.landmarks import LIMB_LANDMARK, MIRROR
from core.body import JOINT_INDEX


def _landmarks_at(joints):
    """(39, D) landmarks whose limb landmarks sit at our limb joints (16, D)."""
    out = np.zeros((39, joints.shape[1]))
    for name, k in LIMB_LANDMARK.items():
        out[k] = joints[JOINT_INDEX[name]]
    return out


def test_mirrored_frames_are_found_and_their_3d_relabelled(rng):
    true_xy = rng.uniform(0.0, 500.0, (4, 16, 2))
    landmarks = np.stack([_landmarks_at(p) for p in true_xy])
    # frames 1 and 3 read with the sides swapped (a figure taken as seen from behind)
    landmarks[[1, 3]] = landmarks[[1, 3]][:, MIRROR]
    mirror = matched_labelling(landmarks, true_xy)
    np.testing.assert_array_equal(mirror, [False, True, False, True])
    world = np.stack([_landmarks_at(np.concatenate([p, np.zeros((16, 1))], axis=1))
                      for p in true_xy])
    world[[1, 3]] = world[[1, 3]][:, MIRROR]
    joints = model_joints_3d({"world": world}, mirror)
    np.testing.assert_allclose(joints[:, LIMB, :2], true_xy[:, LIMB])


def test_body_up_points_from_the_hips_to_the_head_top():
    xy = np.zeros((16, 2))
    xy[JOINT_INDEX["hip_l"]] = [10.0, 100.0]
    xy[JOINT_INDEX["hip_r"]] = [30.0, 100.0]
    xy[JOINT_INDEX["head_top"]] = [20.0, 0.0]
    np.testing.assert_allclose(body_up(xy), [0.0, -100.0])
