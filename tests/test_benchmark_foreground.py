"""benchmarks/foreground_oracle.py: the true skeleton's block mask and the off-body share."""

import numpy as np
import pytest

from benchmarks.experiments.foreground_oracle import off_body_share, true_body_mask
from core.body import JOINT_INDEX, JOINTS, REST_POSE_UNIT


def front_pose(height_px=400.0, origin=(300.0, 50.0)):
    """The rest pose seen from the front, (16, 2) pixels: x = origin x + side, y down."""
    return np.array([[origin[0] + height_px * REST_POSE_UNIT[n][0],
                      origin[1] + height_px * (1.0 - REST_POSE_UNIT[n][2])] for n in JOINTS])


def test_true_body_mask_covers_the_blocks_and_not_the_background():
    pose = front_pose()
    offset = np.array([100.0, 20.0])
    mask = true_body_mask((500, 400), pose, offset, px_per_height=400.0)
    assert mask.dtype == np.float32 and mask.shape == (500, 400)

    def at(point):
        x, y = np.round(point - offset).astype(int)
        return mask[y, x]

    # middle of the left shin and of the trunk: inside; beside the shin by 1.5 of its block's
    # half width (0.35 x 0.246 H / 2 = 17 px), and far beside the trunk: outside
    shin_mid = (pose[JOINT_INDEX["knee_l"]] + pose[JOINT_INDEX["ankle_l"]]) / 2
    trunk_mid = (pose[JOINT_INDEX["neck"]] + pose[JOINT_INDEX["pelvis"]]) / 2
    assert at(shin_mid) == pytest.approx(1.0)
    assert at(trunk_mid) == pytest.approx(1.0)
    assert at(shin_mid + [26.0, 0.0]) == pytest.approx(0.0)
    assert at(trunk_mid + [180.0, 0.0]) == pytest.approx(0.0)
    # the shin's block runs 20 % past the ankle (its extension, into the foot)
    shin = pose[JOINT_INDEX["ankle_l"]] - pose[JOINT_INDEX["knee_l"]]
    assert at(pose[JOINT_INDEX["ankle_l"]] + 0.1 * shin) == pytest.approx(1.0)
    assert at(pose[JOINT_INDEX["ankle_l"]] + 0.3 * shin) == pytest.approx(0.0)


def test_off_body_share_counts_wrong_joints_away_from_every_bone():
    """Three frames of the front pose (torso 128 px): on frame 1 every joint is off (not
    scored); on frame 2 the left wrist sits 0.5 torso to the side of the body (wrong, off)
    and the right knee on the middle of the spine (wrong, on a bone); on frame 3 the head top
    is 0.1 torso off (not wrong) and the left ankle 0.5 torso off but not scored."""
    truth = np.repeat(front_pose()[None], 3, axis=0)
    torso = np.hypot(*(truth[0, JOINT_INDEX["pelvis"]] - truth[0, JOINT_INDEX["neck"]]))
    tracks = truth.copy()
    tracks[0] += 300.0
    tracks[1, JOINT_INDEX["wrist_l"], 0] += 0.5 * torso
    tracks[1, JOINT_INDEX["knee_r"]] = (truth[1, JOINT_INDEX["pelvis"]]
                                        + truth[1, JOINT_INDEX["chest"]]) / 2
    tracks[2, JOINT_INDEX["head_top"], 0] += 0.1 * torso
    tracks[2, JOINT_INDEX["ankle_l"], 0] += 0.5 * torso
    scored = [j for j in range(len(JOINTS)) if j != JOINT_INDEX["ankle_l"]]
    assert off_body_share(tracks, truth, scored) == (2, 0.5)
    assert off_body_share(truth, truth, scored) == (0, 0.0)
