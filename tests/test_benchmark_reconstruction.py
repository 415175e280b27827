"""benchmarks/reconstruction.py: the actor's stature the 3D rows solve at."""

import json

import pytest

from benchmarks.reconstruction import actor_stature_m


def test_actor_stature_is_the_head_top_over_the_lower_ankle(tmp_path):
    """A made-up gt.json of a 1.6 m actor: the lower ankle joint 0.039 H above the floor, the
    head top at H; one frame with the head bobbing down and one with both feet lifted do not
    move the median."""
    height = 1.6
    ankle = 0.039 * height
    head = [height, height, height - 0.05, height + 0.2, height]
    left = [ankle, ankle + 0.1, ankle, ankle + 0.2, ankle + 0.3]
    right = [ankle + 0.2, ankle, ankle, ankle + 0.2, ankle]
    joints = {name: {"xyz_world": [[0.0, 0.0, z] for z in zs]}
              for name, zs in (("head_top", head), ("ankle_l", left), ("ankle_r", right))}
    (tmp_path / "gt.json").write_text(json.dumps({"joints": joints}), encoding="utf-8")
    assert actor_stature_m(str(tmp_path)) == pytest.approx(height)
    (tmp_path / "gt.json").write_text(json.dumps({"joints": {"head_top": {"xy": []}}}),
                                      encoding="utf-8")
    assert actor_stature_m(str(tmp_path)) is None
