"""Known-answer tests of core.sample.metrics, and its agreement with the reference ../shared/bench/score.py."""

import json
import pathlib
import subprocess
import sys

import numpy as np
import pytest

from core.sample.metrics import bone_spread_mm, normalised_errors, procrustes_align, score_2d, score_3d, torso_px
from core.body import BONES, JOINT_INDEX, JOINTS, REST_POSE_UNIT

SCORE_PY = pathlib.Path(__file__).resolve().parents[2] / "shared" / "bench" / "score.py"
ALL = list(range(len(JOINTS)))


def standing_track(frames, torso=100.0):
    """True 2D joints: the rest pose scaled so neck-to-pelvis is `torso` px, drifting right 3 px/frame."""
    rest = np.array([REST_POSE_UNIT[name] for name in JOINTS])
    scale = torso / (REST_POSE_UNIT["neck"][2] - REST_POSE_UNIT["pelvis"][2])
    xy = np.stack([480.0 + scale * rest[:, 0], 500.0 - scale * rest[:, 2]], axis=1)
    return np.stack([xy + [3.0 * t, 0.0] for t in range(frames)])


def offset_prediction(true_xy, torso_offsets, torso):
    """Each joint moved right by its offset in torso lengths (NaN = no prediction)."""
    pred = true_xy.copy()
    pred[:, :, 0] += np.asarray(torso_offsets) * torso
    return pred


OFFSETS = [0.05] * 4 + [0.15] * 4 + [0.3] * 4 + [0.6] * 2 + [np.nan] * 2


def test_torso_is_the_median_neck_to_pelvis_length():
    true_xy = standing_track(5, torso=80.0)
    true_xy[2, JOINT_INDEX["pelvis"], 1] += 40.0  # one frame longer: the median ignores it
    assert torso_px(true_xy) == pytest.approx(80.0, abs=1e-9)


def test_pck_lost_and_mean_error_on_known_offsets():
    true_xy = standing_track(11)
    pred = offset_prediction(true_xy, OFFSETS, 100.0)
    visible = np.ones((11, 16), bool)
    r = score_2d(pred, true_xy, visible, ALL)
    assert r["torso_px"] == pytest.approx(100.0, abs=1e-9)
    assert r["pck10"] == pytest.approx(4 / 16)
    assert r["pck20"] == pytest.approx(8 / 16)
    assert r["lost"] == pytest.approx(4 / 16)  # the two at 0.6 and the two missing
    # mean of min(e, 2): missing predictions count as 2
    assert r["mean_err"] == pytest.approx((4 * 0.05 + 4 * 0.15 + 4 * 0.3 + 2 * 0.6 + 2 * 2) / 16)
    assert r["pck20_visible"] == pytest.approx(0.5)
    assert "pck20_occluded" not in r


def test_frame_one_is_not_scored():
    true_xy = standing_track(6)
    pred = true_xy.copy()
    pred[0] += 1000.0
    r = score_2d(pred, true_xy, np.ones((6, 16), bool), ALL)
    assert (r["pck10"], r["lost"], r["mean_err"]) == (1.0, 0.0, 0.0)
    assert normalised_errors(pred, true_xy, ALL).shape == (16, 5)


def test_scored_joints_and_visibility_split():
    true_xy = standing_track(5)
    pred = offset_prediction(true_xy, OFFSETS, 100.0)
    visible = np.ones((5, 16), bool)
    visible[:, :4] = False  # the four joints 0.05 torso off are hidden
    scored = list(range(4, 16))  # and not scored: 12 joints left
    r = score_2d(pred, true_xy, visible, scored)
    assert r["pck20"] == pytest.approx(4 / 12)
    assert r["pck20_visible"] == pytest.approx(4 / 12)
    assert "pck20_occluded" not in r
    r = score_2d(pred, true_xy, visible, ALL)
    assert r["pck20_occluded"] == pytest.approx(1.0)
    assert r["pck20_visible"] == pytest.approx(4 / 12)


def walking_skeleton(rng, frames=9):
    """True 3D joints in camera space, metres: the rest pose 4 m in front, swaying."""
    rest = np.array([REST_POSE_UNIT[name] for name in JOINTS]) * 1.75
    cam = np.stack([rest[:, 0], -rest[:, 2], rest[:, 1]], axis=1) + [0.0, 0.9, 4.0]
    sway = rng.normal(0.0, 0.01, size=(frames, 16, 3))
    return cam[None] + sway


def test_3d_translation_costs_only_absolute_error(rng):
    true_xyz = walking_skeleton(rng)
    shift = np.array([0.03, -0.04, 0.0])  # 50 mm
    r = score_3d(true_xyz + shift, true_xyz)
    assert r["mpjpe_mm"] == pytest.approx(0.0, abs=1e-9)
    assert r["pa_mpjpe_mm"] == pytest.approx(0.0, abs=1e-6)
    assert r["abs_mpjpe_mm"] == pytest.approx(50.0, abs=1e-9)
    assert r["accel_mm"] == pytest.approx(0.0, abs=1e-9)


def test_procrustes_undoes_a_similarity_transform(rng):
    target = rng.normal(size=(16, 3))
    angle = 0.7
    rotation = np.array([[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0], [0, 0, 1]])
    source = 1.3 * target @ rotation.T + [1.0, 2.0, 3.0]
    np.testing.assert_allclose(procrustes_align(source, target), target, atol=1e-9)
    true_xyz = walking_skeleton(rng)
    pred = np.stack([0.8 * f @ rotation.T + [0.2, 0.0, 1.0] for f in true_xyz])
    assert score_3d(pred, true_xyz)["pa_mpjpe_mm"] == pytest.approx(0.0, abs=1e-6)


def test_acceleration_error_of_a_quadratic_drift(rng):
    true_xyz = walking_skeleton(rng)
    t = np.arange(len(true_xyz))[:, None, None]
    # drift d(t) = a t^2 along x: second difference 2a everywhere
    a = 0.002
    pred = true_xyz + a * t ** 2 * np.array([1.0, 0.0, 0.0])
    r = score_3d(pred, true_xyz)
    assert r["accel_mm"] == pytest.approx(2 * a * 1000, abs=1e-9)
    assert r["mpjpe_mm"] == pytest.approx(0.0, abs=1e-9)  # every joint drifts with the pelvis


def test_bone_spread_of_one_stretching_bone(rng):
    xyz = np.repeat(walking_skeleton(rng, frames=1), 4, axis=0)
    shin = [b for b in BONES if b[0] == "shin_l"][0]
    head, tail = JOINT_INDEX[shin[1]], JOINT_INDEX[shin[2]]
    direction = (xyz[0, tail] - xyz[0, head]) / np.linalg.norm(xyz[0, tail] - xyz[0, head])
    # the shin's length alternates +-10 mm around its rest length: std 10 mm on 1 of 15 bones
    for frame, delta in enumerate([0.01, -0.01, 0.01, -0.01]):
        xyz[frame, tail] += delta * direction
    assert bone_spread_mm(xyz) == pytest.approx(10.0 / 15, abs=1e-6)


def write_case(folder, true_xy, visible, true_xyz):
    joints = {name: {"xy": true_xy[:, i].tolist(), "visible": visible[:, i].tolist(),
                     "xyz_cam": true_xyz[:, i].tolist()} for i, name in enumerate(JOINTS)}
    gt = {"clip": "clip.mp4", "image_size": [960, 540], "fps": 30,
          "frames": list(range(1, len(true_xy) + 1)), "camera": {"focal_px": 900.0}, "joints": joints}
    (folder / "gt.json").write_text(json.dumps(gt))
    markers = {"image_size": [960, 540], "frame": 1,
               "joints": {name: true_xy[0, i].tolist() for i, name in enumerate(JOINTS)}}
    (folder / "markers.json").write_text(json.dumps(markers))
    (folder / "clip.mp4").write_bytes(b"")


@pytest.mark.skipif(not SCORE_PY.is_file(), reason="../shared/bench/score.py is not on this machine")
def test_agrees_with_score_py_on_constructed_case(tmp_path, rng):
    from benchmarks.cases import load_case, prediction_xy, tracks_from_ground_truth
    from benchmarks.run import check_agreement
    from core.io.formats import Skeleton3D, Tracks, read_tracks, write_skeleton, write_tracks

    frames = 12
    true_xy = standing_track(frames)
    visible = rng.random((frames, 16)) > 0.2
    true_xyz = walking_skeleton(rng, frames)
    write_case(tmp_path, true_xy, visible, true_xyz)
    pred = true_xy + rng.normal(0.0, 15.0, size=true_xy.shape)
    pred[5:, JOINT_INDEX["wrist_l"]] = np.nan  # a lost joint
    tracks = Tracks(image_size=(960, 540), fps=30.0, frames=np.arange(1, frames + 1), xy=pred,
                    confidence=np.ones((frames, 16)))
    write_tracks(tmp_path / "tracks.json", tracks)
    skeleton = Skeleton3D(frames=np.arange(1, frames + 1),
                          xyz=true_xyz + rng.normal(0.0, 0.03, size=true_xyz.shape),
                          focal_px=900.0, principal_point=np.array([479.5, 269.5]))
    write_skeleton(tmp_path / "skeleton.json", skeleton)
    done = subprocess.run([sys.executable, str(SCORE_PY), str(tmp_path), str(tmp_path / "tracks.json"),
                           str(tmp_path / "skeleton.json")], capture_output=True, text=True, check=True)
    reference = json.loads(done.stdout)

    case = load_case(tmp_path)
    ours = score_2d(prediction_xy(read_tracks(tmp_path / "tracks.json"), case), case.true_xy,
                    case.visible, case.scored)
    ours.update(score_3d(skeleton.xyz, case.true_xyz))
    check_agreement(ours, reference, "constructed case")
    assert 0.0 < ours["pck20"] < 1.0 and ours["lost"] > 0.0

    # tracks made from gt.json score perfectly with both scorers
    write_tracks(tmp_path / "gt.tracks.json", tracks_from_ground_truth(case))
    done = subprocess.run([sys.executable, str(SCORE_PY), str(tmp_path), str(tmp_path / "gt.tracks.json")],
                          capture_output=True, text=True, check=True)
    perfect = json.loads(done.stdout)
    assert (perfect["pck10"], perfect["lost"]) == (1.0, 0.0)


def test_disagreement_is_reported():
    from benchmarks.run import Disagreement, check_agreement
    check_agreement({"pck20": 0.51234}, {"pck20": 0.5123}, "rounding")
    with pytest.raises(Disagreement, match="pck20"):
        check_agreement({"pck20": 0.5130}, {"pck20": 0.5123}, "off")
    with pytest.raises(Disagreement, match="lacks"):
        check_agreement({}, {"lost": 0.0}, "missing")
