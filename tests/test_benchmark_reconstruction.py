"""benchmarks/reconstruction.py: the actor's stature the 3D rows solve at."""

import json

import numpy as np
import pytest

from benchmarks.reconstruction import actor_stature_m


def test_actor_stature_is_the_head_top_over_the_lower_ankle_standing_tallest(tmp_path):
    """A made-up gt.json of a 1.6 m actor: the lower ankle joint 0.039 H above the floor, the
    head top at H on the frames the actor stands; crouched 0.3 m lower on 7 of 10 frames, one
    frame with both feet lifted with the head: the stature is still H."""
    height = 1.6
    ankle = 0.039 * height
    head = [height - 0.3] * 7 + [height, height + 0.2, height]
    left = [ankle] * 7 + [ankle + 0.1, ankle + 0.2, ankle]
    right = [ankle + 0.1] * 7 + [ankle, ankle + 0.2, ankle + 0.3]
    joints = {name: {"xyz_world": [[0.0, 0.0, z] for z in zs]}
              for name, zs in (("head_top", head), ("ankle_l", left), ("ankle_r", right))}
    (tmp_path / "gt.json").write_text(json.dumps({"joints": joints}), encoding="utf-8")
    assert actor_stature_m(str(tmp_path)) == pytest.approx(height)
    (tmp_path / "gt.json").write_text(json.dumps({"joints": {"head_top": {"xy": []}}}),
                                      encoding="utf-8")
    assert actor_stature_m(str(tmp_path)) is None


def test_an_actor_who_never_stands_gets_the_height_of_their_bones(tmp_path):
    """core.body's rest pose at 1.8 m: standing, the head top's rise gives 1.8 m. The same pose
    laid level (turned a right angle about X, lifted so its lowest joint is 0.1 m above the
    floor), the head top is under half a metre up; the bones still stand for 1.8 m, and that is
    taken."""
    from core.body import JOINTS, REST_POSE_UNIT

    height = 1.8
    rest = {j: height * np.asarray(REST_POSE_UNIT[j], np.float64) for j in JOINTS}
    level = {j: np.array([p[0], -p[2], p[1]]) for j, p in rest.items()}   # Z -> -Y, Y -> Z
    low = min(p[2] for p in level.values())
    for pose in (rest, {j: p + [0.0, 0.0, 0.1 - low] for j, p in level.items()}):
        joints = {j: {"xyz_world": [p.tolist()] * 3} for j, p in pose.items()}
        (tmp_path / "gt.json").write_text(json.dumps({"joints": joints}), encoding="utf-8")
        assert actor_stature_m(str(tmp_path)) == pytest.approx(height, rel=1e-6)
    assert max(p[2] for p in pose.values()) < 0.5
