"""The loss detector (core/tracks/loss.py): its formula by hand, its settings checked, and on the
seeded synthetic figure of tests/test_tracker.py an arm that jumps away beyond the block
search's reach is flagged (``TrackingRun.held``) on the frames it is lost and not before."""

import numpy as np
import pytest

from core.errors import VidmocapError
from core.body import JOINT_INDEX
from core.tracks.loss import LossDetector
from core.tracks.tracker import TrackerOptions, TrackingRun

from test_tracker import SyntheticSource, markers_for, pose, render

JUMP_FRAME = 7
JUMP_DEG = -90.0      # the left arm turns up and out about the shoulder between frames 6 and 7


def test_detector_formula_by_hand():
    # joint 0 is placed, part 0 runs 0 -> 1, part 1 runs 1 -> 2, joint 3 is placed with joint 2
    detector = LossDetector([1, 2], [0, 1], slack=0.05, span=0.4, start_frames=2,
                            level_power=0.5, placed={3: 2})
    no_gap = np.full(4, np.nan)
    none = np.zeros(4, bool)
    for _ in range(2):   # D_start = 10 and 20
        np.testing.assert_allclose(detector.update(np.array([0, 10, 20, 0.0]), no_gap, none),
                                   1.0)
    # part 0: flow gap 0.25 -> 1 - (0.25 - 0.05) / 0.4 = 0.5; D 40 against 10 -> 0.25 ** 0.5
    # = 0.5; own 0.25. Part 1 matches as on its first frames (own 1) but hangs from joint 1.
    d = np.array([0, 40.0, 20, 0])
    gaps = np.array([np.nan, 0.25, 0.0, np.nan])
    np.testing.assert_allclose(detector.update(d, gaps, none), [1.0, 0.25, 0.25, 0.25])
    np.testing.assert_allclose(detector.own, [0.25, 1.0])
    # the same frame with joint 1 keyed: 1 there, and its child hangs from a held joint
    keyed = np.array([False, True, False, False])
    np.testing.assert_allclose(detector.update(d, gaps, keyed), [1.0, 1.0, 1.0, 1.0])
    # D 90 against 20 -> (2 / 9) ** 0.5; no admissible match: 0
    conf = detector.update(np.array([0, np.inf, 90.0, 0]), no_gap, none)
    np.testing.assert_allclose(detector.own, [0.0, np.sqrt(2 / 9)])
    np.testing.assert_allclose(conf, [1.0, 0.0, 0.0, 0.0])


def test_detector_rejects_bad_settings():
    with pytest.raises(VidmocapError):
        LossDetector([1], [0, 1])
    with pytest.raises(VidmocapError):
        LossDetector([1], [0], span=0.0)
    for bad in ({"loss_flow_span": 0.0}, {"loss_flow_slack": -0.1}, {"loss_start_frames": 0},
                {"loss_level_power": -1.0}):
        with pytest.raises(VidmocapError):
            TrackerOptions(**bad)


def jump_pose(frame):
    xy = pose(frame)
    if frame >= JUMP_FRAME:
        angle = np.radians(JUMP_DEG)
        rot = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
        shoulder = xy[JOINT_INDEX["shoulder_l"]].copy()
        for name in ("elbow_l", "wrist_l"):
            xy[JOINT_INDEX[name]] = shoulder + rot @ (xy[JOINT_INDEX[name]] - shoulder)
    return xy


class JumpingArmSource(SyntheticSource):
    """The figure of tests/test_tracker.py whose left arm jumps 90 deg on frame 7, beyond the
    block search's reach: the tracker loses it there."""

    def frames(self, first=None, last=None):
        first, last = self.frame_range(first, last)
        for number in range(first, last + 1):
            yield number, render(jump_pose(number), self.rng, self.background)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_an_arm_that_jumps_away_is_flagged(seed):
    run = TrackingRun(JumpingArmSource(np.random.default_rng(seed), count=10), markers_for())
    for _ in run.steps():
        pass
    conf = np.array(run.held)
    truth = np.array([jump_pose(f) for f in run.frames])
    err = np.hypot(*(np.array(run.xy) - truth).transpose(2, 0, 1))
    for name in ("elbow_l", "wrist_l"):
        j = JOINT_INDEX[name]
        row = JUMP_FRAME - 1
        assert err[:row, j].max() < 4.0 and err[row:row + 2, j].min() > 30.0   # held, then lost
        assert conf[1:row, j].min() >= 0.75, np.round(conf[:, j], 2)            # held: high
        assert conf[row:row + 2, j].max() < 0.3, np.round(conf[:, j], 2)         # lost: low


def test_auc_of_the_classifier_benchmark_by_hand():
    from benchmarks.experiments.loss_detector import auc_lower

    assert auc_lower(np.array([0.1, 0.2]), np.array([0.8, 0.9])) == 1.0   # lost all lower
    assert auc_lower(np.array([0.9]), np.array([0.1])) == 0.0
    # one of the two good ones ties with the lost one (half), the other scores higher
    assert auc_lower(np.array([0.5]), np.array([0.5, 0.9])) == 0.75
