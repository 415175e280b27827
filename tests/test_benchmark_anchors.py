"""The benchmark's issue-12 pieces: the model-alone offsets and labelling, MediaPipe's landmarks as
tracks (missing frames lost, as score.py counts them), the 14-joint scoring checked against
score.py, and the made two-people case's geometry."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from benchmarks import anchors_mediapipe, anchors_model, made_cases, run
from benchmarks.cases import load_case, prediction_xy
from core.io.formats import read_tracks
from core.tracks.landmarks import LIMB_LANDMARK, MIRROR
from core.sample.metrics import score_2d
from core.body import JOINT_INDEX, JOINTS

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _landmarks(rng):
    xy = rng.uniform(100.0, 300.0, (39, 2))
    xy[[11, 12]] = [[180.0, 120.0], [220.0, 120.0]]  # shoulders
    xy[[23, 24]] = [[185.0, 220.0], [215.0, 220.0]]  # hips
    return xy


def test_offsets_turn_and_scale_with_the_body():
    rng = np.random.default_rng(3)
    xy = _landmarks(rng)
    joints = rng.uniform(100.0, 300.0, (16, 2))
    offsets = anchors_model.learn_offsets(xy, joints)
    np.testing.assert_allclose(anchors_model.place_joints(xy, offsets), joints, atol=1e-9)
    # the body turned by 40 degrees, scaled by 1.5 and moved: the joints follow exactly
    a = np.radians(40.0)
    rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    moved = 1.5 * xy @ rot.T + [30.0, -12.0]
    np.testing.assert_allclose(anchors_model.place_joints(moved, offsets),
                               1.5 * joints @ rot.T + [30.0, -12.0], atol=1e-9)


def test_labelling_nearest_the_previous_frame():
    rng = np.random.default_rng(4)
    xy = _landmarks(rng)
    previous = np.zeros((16, 2))
    for name, k in LIMB_LANDMARK.items():
        previous[JOINT_INDEX[name]] = xy[k]
    order, mirrored = anchors_model.nearest_labelling(xy, previous)
    assert not mirrored and np.array_equal(order, np.arange(39))
    order, mirrored = anchors_model.nearest_labelling(xy[MIRROR], previous)
    assert mirrored
    np.testing.assert_array_equal(xy[MIRROR][order], xy)


def _mediapipe_document(n, missing):
    rng = np.random.default_rng(5)
    frames = []
    for k in range(n):
        points = np.column_stack([rng.uniform(50, 250, (33, 2)), rng.uniform(0, 1, 33)])
        frames.append(None if k in missing else points.tolist())
    return {"image_size": [320, 240], "frames": list(range(1, n + 1)), "landmarks": frames}


def test_mediapipe_landmarks_as_tracks():
    document = _mediapipe_document(4, {2})
    tracks = anchors_mediapipe.tracks_from_landmarks(document, 30.0)
    assert tracks.xy.shape == (4, 16, 2)
    wrist = JOINT_INDEX["wrist_l"]
    np.testing.assert_allclose(tracks.xy[0, wrist], document["landmarks"][0][15][:2])
    assert np.isnan(tracks.xy[2]).all() and not np.isnan(tracks.xy[[0, 1, 3]]).any()
    data = anchors_mediapipe.tracks_document(tracks)
    assert data["joints"]["neck"]["xy"][2] is None
    assert len(anchors_mediapipe.SHARED_JOINTS) == 14
    assert "head_top" not in anchors_mediapipe.SHARED_JOINTS
    assert "chest" not in anchors_mediapipe.SHARED_JOINTS


def _tiny_case(folder, n=5):
    """A case folder: a still figure's gt.json and markers.json, 16 joints, n frames."""
    rng = np.random.default_rng(6)
    base = rng.uniform(60.0, 200.0, (16, 2))
    base[JOINT_INDEX["neck"]], base[JOINT_INDEX["pelvis"]] = (160.0, 80.0), (160.0, 180.0)
    gt = {"image_size": [320, 240], "fps": 30, "frames": list(range(1, n + 1)),
          "joints": {name: {"xy": [base[j].tolist()] * n, "visible": [True] * n}
                     for j, name in enumerate(JOINTS)}}
    os.makedirs(folder)
    with open(os.path.join(folder, "gt.json"), "w") as f:
        json.dump(gt, f)
    with open(os.path.join(folder, "markers.json"), "w") as f:
        json.dump({"image_size": [320, 240], "frame": 1,
                   "joints": {name: base[j].tolist() for j, name in enumerate(JOINTS)}}, f)
    with open(os.path.join(folder, "clip.mp4"), "wb"):
        pass
    return base


@pytest.mark.skipif(not os.path.isfile(run.SCORE_PY), reason="needs ../shared/bench/score.py")
def test_scores_on_14_joints_agree_with_score_py(tmp_path):
    folder = str(tmp_path / "case")
    base = _tiny_case(folder)
    case = load_case(folder)
    # MediaPipe-like tracks: off by 15 px on the limbs, no person on frame 3, head_top far off
    tracks = anchors_mediapipe.tracks_from_landmarks(_mediapipe_document(5, {2}), 30.0)
    tracks.xy[:] = base + [15.0, 0.0]
    tracks.xy[:, JOINT_INDEX["head_top"]] += 400.0
    tracks.xy[2] = np.nan
    path = str(tmp_path / "mediapipe.tracks.json")
    from core.io.formats import write_json
    write_json(path, anchors_mediapipe.tracks_document(tracks))
    shared = run.shared_scored(case)
    assert [JOINTS[j] for j in shared] == list(anchors_mediapipe.SHARED_JOINTS)
    ours = score_2d(prediction_xy(read_tracks(path), case), case.true_xy, case.visible, shared)
    # 14 joints x 4 frames: frame 3 lost, the others within 0.15 torso
    assert ours["pck20"] == pytest.approx(0.75) and ours["lost"] == pytest.approx(0.25)
    subset = run.subset_case_dir(case, str(tmp_path / "work"), shared)
    run.check_agreement(ours, run.run_score_py(run.SCORE_PY, subset, path), "tiny/14")
    all16 = score_2d(prediction_xy(read_tracks(path), case), case.true_xy, case.visible,
                     case.scored)
    run.check_agreement(all16, run.run_score_py(run.SCORE_PY, folder, path), "tiny/16")
    assert all16["pck20"] < ours["pck20"]


def test_two_people_case_marks_the_smallest_person():
    marked, others, heights = made_cases.two_people_motions()
    eye = np.array([0.0, -4.5, 1.5])
    top, ankle = JOINT_INDEX["head_top"], JOINT_INDEX["ankle_l"]

    def apparent(xyz, height):
        # apparent size ~ height / distance from the eye
        return height / np.linalg.norm(xyz[:, JOINT_INDEX["pelvis"]] - eye, axis=1)
    mine = apparent(marked, heights[0])
    for person, height in zip(others, heights[1:]):
        assert (apparent(person, height) > mine).all()
    assert (marked[:, top, 2] > marked[:, ankle, 2]).all()  # standing, on the floor
    # the near walker crosses the marked one's line of sight mid-clip
    near = others[0][:, JOINT_INDEX["pelvis"], 0]
    far = marked[:, JOINT_INDEX["pelvis"], 0]
    assert near[0] > far[0] and near[-1] < far[-1]


def test_passers_by_case_passes_someone_of_the_same_size_in_front():
    marked, (front, behind), heights = made_cases.passers_by_motions()
    eye = np.array([0.0, -4.5, 1.5])
    pelvis = JOINT_INDEX["pelvis"]

    def distance(xyz):
        return np.linalg.norm(xyz[:, pelvis] - eye, axis=1)
    # the one in front is nearer, yet about the marked one's size in the image (size alone
    # cannot tell them apart), and the one behind is further
    assert (distance(front) < distance(marked)).all() and (distance(behind) > distance(marked)).all()
    ratio = (heights[1] / distance(front)) / (heights[0] / distance(marked))
    assert (ratio > 0.9).all() and (ratio < 1.2).all()
    # they walk opposite ways and cross mid-clip
    x_marked, x_front = marked[:, pelvis, 0], front[:, pelvis, 0]
    assert x_front[0] < x_marked[0] and x_front[-1] > x_marked[-1]


def test_the_detector_option_of_our_tracker():
    from benchmarks.worker import detector_tracker
    assert callable(detector_tracker("off"))
    done = subprocess.run([sys.executable, "benchmarks/corrections.py", "--detector", "sideways"],
                          cwd=REPO, capture_output=True, text=True)
    assert done.returncode == 2 and "--detector" in done.stderr


def test_page_judges_issue_12_targets_on_fake_rows():
    import datetime
    from types import SimpleNamespace

    from benchmarks import page
    cases = [SimpleNamespace(name="walk", frames=np.arange(1, 11), image_size=(960, 540),
                             true_xyz=np.zeros(1)),
             SimpleNamespace(name="real-goalkeeper", frames=np.arange(1, 11),
                             image_size=(320, 240), true_xyz=None)]
    pck = {"vidmocap": 0.97, "vidmocap-off": 0.7, "model-alone": 0.8, "mediapipe": 0.9, "lk": 0.3}
    rows = []
    for case in cases:
        for method, value in pck.items():
            metrics = {"torso_px": 80.0, "pck10": value / 2, "pck20": value, "lost": 1 - value,
                       "mean_err": 0.1}
            rows.append(dict(metrics, case=case.name, method=method, j14=dict(metrics),
                             fps=20.0, fps_cpu=21.0, pck20_per_joint={"neck": value}))
    speed = [{"case": "walk", "method": m, "frames": 10, "wall_seconds": 1.0, "cpu_seconds": 1.0,
              "fps": f} for m, f in (("vidmocap", 16.0), ("vidmocap-off", 40.0),
                                     ("mediapipe", 18.0))]
    now = datetime.datetime.now(datetime.timezone.utc)
    context = {"command": "run.py", "started": now, "finished": now, "load_before": (3, 2, 1),
               "load_after": (3, 2, 1), "cpu": 1, "nproc": 2, "cpu_model": "x", "score_py": None,
               "work": "/tmp/w", "skip_3d": True, "has_reconstruction": True,
               "memory_clip": "walk", "skip_retarget": True, "bvh_dir": None, "ours": "vidmocap"}
    text = page.render(cases, rows, [], [], context, rows_speed=speed)
    assert "| walk | 0.970 / 0.030 | 0.700 / 0.300 | 0.800 / 0.200 | 0.300 / 0.700 |" in text
    assert "above MediaPipe by >= 0.05" in text and "margin +0.070; below on: none" in text
    assert "| real-goalkeeper pck20 >= 0.65 | 0.970 | **met** |" in text
    # whole-process speed: 16 fps >= 15, but 16 / 18 = 0.89 of MediaPipe's
    assert "(slowest: walk) | 16.0 | **met** |" in text
    assert "| 0.89 | **met** |" in text and "the machine was busy" in text


def _assert_rigid_resting_on(xyz, joints):
    """Every bone of xyz (F, 16, 3) one length on all frames, and the lowest of ``joints``
    (names) at one height above the floor (Z = 0) on every frame."""
    from core.sample.metrics import bone_lengths_over_frames
    lengths = bone_lengths_over_frames(xyz)
    np.testing.assert_allclose(lengths, lengths[:1].repeat(len(xyz), 0), atol=1e-9)
    lowest = xyz[:, [JOINT_INDEX[n] for n in joints], 2].min(axis=1)
    assert lowest.min() > 0.0 and np.ptp(lowest) < 1e-9


def test_made_held_out_like_motions():
    bend = made_cases.bend_over_motion()
    raised = made_cases.arms_raised_motion()
    bow = made_cases.bow_motion()
    for xyz in (bend, raised, bow):
        _assert_rigid_resting_on(xyz, ("ankle_l", "ankle_r"))  # standing on the floor
    # the bend: the trunk (pelvis -> neck) within 35 degrees of horizontal at the bottom
    trunk = bend[:, JOINT_INDEX["neck"]] - bend[:, JOINT_INDEX["pelvis"]]
    tilt = np.degrees(np.arctan2(np.hypot(trunk[:, 0], trunk[:, 1]), trunk[:, 2]))
    assert tilt[0] < 10.0 and tilt.max() > 55.0
    # the bow: the trunk within 20 degrees of horizontal at the bottom, the knees near straight
    trunk = bow[:, JOINT_INDEX["neck"]] - bow[:, JOINT_INDEX["pelvis"]]
    tilt = np.degrees(np.arctan2(np.hypot(trunk[:, 0], trunk[:, 1]), trunk[:, 2]))
    assert tilt[0] < 10.0 and tilt.max() > 70.0
    # arms raised: both wrists above the head's top at the peak, below the shoulders at the start
    for side in ("l", "r"):
        wrist = raised[:, JOINT_INDEX[f"wrist_{side}"], 2]
        assert wrist.max() > raised[:, JOINT_INDEX["head_top"], 2].max()
        assert wrist[0] < raised[0, JOINT_INDEX[f"shoulder_{side}"], 2]
    # cartwheels: rigid bones, a hand or a foot on the floor on every frame, the trunk turning
    # right round (upside down once a turn) while the body travels sideways
    wheel = made_cases.cartwheel_motion()
    _assert_rigid_resting_on(wheel, ("wrist_l", "wrist_r", "ankle_l", "ankle_r"))
    trunk = wheel[:, JOINT_INDEX["neck"]] - wheel[:, JOINT_INDEX["pelvis"]]
    assert trunk[0, 2] > 0.0 and trunk[15, 2] < -0.9 * np.linalg.norm(trunk[15])
    assert np.ptp(wheel[:, JOINT_INDEX["pelvis"], 0]) > 2.0
    # the crawl: rigid bones, a knee or a hand on the floor on every frame, the trunk within 20
    # degrees of level and the head top under half the stature, the diagonal pairs swinging in
    # turn, the body travelling forwards
    crawl = made_cases.crawl_motion()
    _assert_rigid_resting_on(crawl, ("wrist_l", "wrist_r", "knee_l", "knee_r"))
    trunk = crawl[:, JOINT_INDEX["neck"]] - crawl[:, JOINT_INDEX["pelvis"]]
    tilt = np.degrees(np.arctan2(trunk[:, 2], np.hypot(trunk[:, 0], trunk[:, 1])))
    assert np.abs(tilt).max() < 20.0
    assert crawl[:, JOINT_INDEX["head_top"], 2].max() < 0.5 * 1.75
    # the left hand leads when the right knee does: their swings along the travel agree
    forward = np.diff(crawl[[0, -1], JOINT_INDEX["pelvis"], :2], axis=0)[0]
    forward /= np.linalg.norm(forward)
    def swing(joint, anchor):
        d = crawl[:, JOINT_INDEX[joint], :2] - crawl[:, JOINT_INDEX[anchor], :2]
        return d @ forward
    hand_l, knee_r = swing("wrist_l", "shoulder_l"), swing("knee_r", "hip_r")
    hand_r = swing("wrist_r", "shoulder_r")
    assert np.corrcoef(hand_l, knee_r)[0, 1] > 0.9 and np.corrcoef(hand_l, hand_r)[0, 1] < -0.9
    assert np.linalg.norm(np.diff(crawl[[0, -1], JOINT_INDEX["pelvis"], :2], axis=0)) > 0.5


def test_a_failed_method_scores_lost(tmp_path):
    folder = str(tmp_path / "case")
    _tiny_case(folder)
    case = load_case(folder)
    path = str(tmp_path / "failed.tracks.json")
    from core.io.formats import write_json
    write_json(path, run.failed_tracks_document(case))
    scores = score_2d(prediction_xy(read_tracks(path), case), case.true_xy, case.visible,
                      case.scored)
    assert scores["pck20"] == 0.0 and scores["lost"] == 1.0
