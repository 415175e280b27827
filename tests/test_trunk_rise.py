"""core.tracks.trunk_rise, the rise limit of shoulders and hips along the trunk: by hand, in the
tracker's prior, and its options."""

import numpy as np
import pytest

from core.errors import VidmocapError
from core.body import JOINT_INDEX
from core.tracks.geometry import trunk_frame
from core.tracks.tracker import TrackerOptions, TrackingRun
from core.tracks.trunk_rise import HELD, RiseLimit, along_trunk, rise_excess

from test_tracker import SyntheticSource, markers_for


def test_heights_along_the_trunk_by_hand():
    """Neck (10, 20), pelvis (10, 120): a trunk 100 px long pointing down the image."""
    frame = trunk_frame(np.array([10.0, 20.0]), np.array([10.0, 120.0]))
    points = np.array([[40.0, 30.0], [-5.0, 45.0], [10.0, 20.0], [10.0, 140.0]])
    np.testing.assert_allclose(along_trunk(points, frame), [0.1, 0.25, 0.0, 1.2], atol=1e-12)
    # marked at 0.1, slack 0.12: 0.25 is 0.03 beyond it, 0.0 within, 1.2 is 0.98 beyond
    np.testing.assert_allclose(rise_excess(points, frame, 0.1, 0.12), [0.0, 0.03, 0.0, 0.98],
                               atol=1e-12)


def test_the_limit_holds_shoulders_and_hips_only():
    names = sorted(name for name, j in JOINT_INDEX.items() if j in HELD)
    assert names == ["hip_l", "hip_r", "shoulder_l", "shoulder_r"]


def test_rise_limit_cost_in_crop_pixels():
    """A marked shoulder 0.2 trunk lengths below the neck; on a later frame the trunk has moved
    and doubled its length, and the crop's corner is at (30, 40): a candidate at the same share
    of the trunk costs 0, one 0.3 lower costs weight x ((0.3 - slack) / scale)^2."""
    xy = np.zeros((16, 2))
    neck, pelvis, shoulder = JOINT_INDEX["neck"], JOINT_INDEX["pelvis"], JOINT_INDEX["shoulder_r"]
    xy[neck], xy[pelvis], xy[shoulder] = (100, 50), (100, 150), (80, 70)
    limit = RiseLimit(xy, weight=2.0, slack=0.1, scale=0.05)
    assert limit.marked[shoulder] == pytest.approx(0.2)
    pos = np.zeros((16, 2))
    pos[neck], pos[pelvis] = (200, 100), (200, 300)
    offset = np.array([30.0, 40.0])
    cost = limit.cost(shoulder, pos, offset)
    candidates = np.array([[170.0, 140.0], [170.0, 200.0]]) - offset
    np.testing.assert_allclose(cost(candidates), [0.0, 2.0 * (0.2 / 0.05) ** 2], atol=1e-9)
    assert limit.cost(JOINT_INDEX["elbow_r"], pos, offset) is None
    assert RiseLimit(xy, weight=0.0, slack=0.1, scale=0.05).cost(shoulder, pos, offset) is None


def test_the_trackers_shoulder_and_hip_priors_carry_the_limit(rng):
    """In a tracking run the shoulders' and hips' priors pay rise_weight x (excess / scale)^2;
    at the marked place nothing."""
    run = TrackingRun(SyntheticSource(rng, count=2), markers_for(), options=TrackerOptions())
    next(run.steps())
    xy = run.xy[0]
    o = TrackerOptions()
    by_tip = {state.tip: state for state in run.parts}
    for name in ("shoulder_l", "hip_r"):
        joint = JOINT_INDEX[name]
        cost = run._limit_cost(by_tip[joint], xy[JOINT_INDEX["chest"]], xy, np.zeros(2))
        trunk = xy[JOINT_INDEX["pelvis"]] - xy[JOINT_INDEX["neck"]]
        lower = xy[joint] + 0.3 * trunk
        expected = o.rise_weight * ((0.3 - o.rise_slack) / o.rise_scale) ** 2
        np.testing.assert_allclose(cost(np.array([xy[joint], lower])), [0.0, expected],
                                   rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("field, value", [("rise_weight", -1.0), ("rise_slack", -0.1),
                                          ("rise_scale", 0.0)])
def test_rise_options_are_range_checked(field, value):
    with pytest.raises(VidmocapError, match=field):
        TrackerOptions(**{field: value})


def test_a_keyed_shoulder_moves_the_limits_reference(rng):
    """A keyframe on frame 3 puts the right shoulder 0.2 trunk lengths lower: from then on
    the limit measures from the keyed height (so it does not pull the correction back); the
    left shoulder, not keyed, keeps its marked height."""
    markers = markers_for()
    shoulder, other = JOINT_INDEX["shoulder_r"], JOINT_INDEX["shoulder_l"]
    neck, pelvis = JOINT_INDEX["neck"], JOINT_INDEX["pelvis"]
    from test_tracker import pose

    keyed_xy = pose(3)
    keyed_xy[shoulder] += 0.2 * (keyed_xy[pelvis] - keyed_xy[neck])
    run = TrackingRun(SyntheticSource(rng, count=4), markers,
                      keyframes={3: {"shoulder_r": tuple(keyed_xy[shoulder])}})
    steps = run.steps()
    next(steps)
    marked = dict(run.rise.marked)
    next(steps)
    assert run.rise.marked == marked
    next(steps)
    pos = run.xy[-1]
    expected = along_trunk(pos[shoulder][None], trunk_frame(pos[neck], pos[pelvis]))[0]
    assert run.rise.marked[shoulder] == pytest.approx(expected)
    assert run.rise.marked[shoulder] == pytest.approx(marked[shoulder] + 0.2, abs=0.03)
    assert run.rise.marked[other] == marked[other]
