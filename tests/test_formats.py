"""The JSON files: round trips of markers, keyframes, tracks and skeletons, and every bad input."""

import json
import math

import numpy as np
import pytest

from core.errors import VidmocapError
from core.io.formats import (Markers, Skeleton3D, Tracks, check_inside, read_keyframes, read_markers,
                          read_skeleton, read_tracks, write_markers, write_skeleton, write_tracks)
from core.body import JOINTS


def _marker_dict(rng, size=(640, 360)):
    return {"image_size": list(size), "frame": 1,
            "joints": {name: [float(rng.uniform(10, size[0] - 10)),
                              float(rng.uniform(10, size[1] - 10))] for name in JOINTS}}


def _write(path, data):
    path.write_text(json.dumps(data) if not isinstance(data, str) else data)
    return path


def test_markers_round_trip(tmp_path, rng):
    xy = rng.uniform(0, 300, (16, 2))
    write_markers(tmp_path / "m.json", Markers(image_size=(320, 320), frame=7, xy=xy))
    back = read_markers(tmp_path / "m.json")
    assert back.image_size == (320, 320) and back.frame == 7
    np.testing.assert_array_equal(back.xy, xy)
    assert list(json.loads((tmp_path / "m.json").read_text())["joints"]) == list(JOINTS)


def test_markers_read_in_joint_order_whatever_the_file_order(tmp_path, rng):
    data = _marker_dict(rng)
    data["joints"] = dict(reversed(list(data["joints"].items())))
    back = read_markers(_write(tmp_path / "m.json", data))
    for i, name in enumerate(JOINTS):
        assert back.xy[i].tolist() == data["joints"][name]


def test_tracks_round_trip(tmp_path, rng):
    xy = rng.uniform(0, 500, (9, 16, 2))
    conf = rng.uniform(0, 1, (9, 16))
    tracks = Tracks(image_size=(640, 360), fps=25.0, frames=np.arange(3, 12), xy=xy,
                    confidence=conf)
    write_tracks(tmp_path / "t.json", tracks)
    back = read_tracks(tmp_path / "t.json")
    assert back.image_size == (640, 360) and back.fps == 25.0
    np.testing.assert_array_equal(back.frames, np.arange(3, 12))
    assert back.frames.dtype == np.int64
    np.testing.assert_allclose(back.xy, xy, atol=5e-4)  # written to 3 decimals
    np.testing.assert_allclose(back.confidence, conf, atol=5e-5)
    assert back.point_error is None  # exact points unless the file says otherwise


def test_tracks_point_error_round_trip(tmp_path, rng):
    tracks = Tracks(image_size=(640, 360), fps=30.0, frames=np.arange(1, 4),
                    xy=rng.uniform(0, 300, (3, 16, 2)), confidence=np.ones((3, 16)),
                    point_error=0.05)
    write_tracks(tmp_path / "t.json", tracks)
    assert json.loads((tmp_path / "t.json").read_text())["point_error"] == 0.05
    assert read_tracks(tmp_path / "t.json").point_error == 0.05


def test_tracks_in_the_benchmark_form_with_gaps(tmp_path):
    joints = {name: {"xy": [[1.0, 2.0], None], "confidence": [1.0, 0.0]} for name in JOINTS}
    back = read_tracks(_write(tmp_path / "t.json", {"image_size": [10, 10], "fps": 30,
                                                     "frames": [1, 2], "joints": joints}))
    assert np.isnan(back.xy[1]).all() and back.xy[0, 0].tolist() == [1.0, 2.0]
    # bare point lists (no confidence) read with confidence 1
    bare = {name: [[1.0, 2.0], [3.0, 4.0]] for name in JOINTS}
    back = read_tracks(_write(tmp_path / "b.json", {"frames": [1, 2], "joints": bare}))
    assert (back.confidence == 1.0).all() and back.image_size == (0, 0)


def test_skeleton_round_trip_with_extra_keys(tmp_path, rng):
    xyz = rng.normal(0, 1, (4, 16, 3)) + [0, 0, 5]
    extra = {"world": {"R_cam_to_world": np.eye(3).tolist(), "t_cam_to_world": [0, 0, 1]},
             "bone_lengths": {"spine": 0.3}}
    skeleton = Skeleton3D(frames=np.arange(1, 5), xyz=xyz, focal_px=900.0,
                          principal_point=np.array([319.5, 179.5]), extra=extra)
    write_skeleton(tmp_path / "s.json", skeleton)
    data = json.loads((tmp_path / "s.json").read_text())
    assert data["units"] == "m" and data["camera"] == {"focal_px": 900.0,
                                                       "principal_point": [319.5, 179.5]}
    back = read_skeleton(tmp_path / "s.json")
    np.testing.assert_allclose(back.xyz, xyz, atol=5e-6)
    assert back.focal_px == 900.0 and back.extra == extra
    np.testing.assert_array_equal(back.frames, [1, 2, 3, 4])


def test_keyframes_in_every_accepted_form(tmp_path):
    one = {"image_size": [100, 100], "frame": 5, "joints": {"wrist_l": [10, 20]}}
    assert read_keyframes(_write(tmp_path / "a.json", one)) == {5: {"wrist_l": (10.0, 20.0)}}
    many = [one, {"image_size": [100, 100], "frame": 9, "joints": {"knee_r": [1.5, 2.5]}},
            {"image_size": [100, 100], "frame": 5, "joints": {"elbow_l": [3, 4]}}]
    assert read_keyframes(_write(tmp_path / "b.json", many)) == {
        5: {"wrist_l": (10.0, 20.0), "elbow_l": (3.0, 4.0)}, 9: {"knee_r": (1.5, 2.5)}}
    wrapped = {"image_size": [100, 100],
               "keyframes": [{"frame": 12, "joints": {"head_top": [50, 5]}}]}
    assert read_keyframes(_write(tmp_path / "c.json", wrapped)) == {12: {"head_top": (50.0, 5.0)}}


def test_check_inside_uses_pixel_centres():
    check_inside({"neck": (-0.5, -0.5), "chest": (99.5, 49.5)}, (100, 50), "m.json", 1)
    with pytest.raises(VidmocapError, match=r"m\.json: joint 'chest' at \(99\.6, 10\.0\) on "
                                            r"frame 3 is outside the 100x50 image"):
        check_inside({"chest": (99.6, 10.0)}, (100, 50), "m.json", 3)


def _bad_markers():
    """(name, change to a valid marker file, expected message) for every bad marker input."""
    def drop(data, key):
        del data[key]

    return [
        ("a list", lambda d: [d], r"not a marker file"),
        ("no joints", lambda d: drop(d, "joints") or d, r"not a marker file"),
        ("tracks, not markers", lambda d: {"frames": [1], "joints": {}}, r"not a marker file"),
        ("unknown joint", lambda d: d["joints"].update(toe_l=[1, 1]) or d,
         r"unknown joint 'toe_l'"),
        ("missing joint", lambda d: d["joints"].pop("knee_r") and d, r"joint 'knee_r' is missing"),
        ("not a pair", lambda d: d["joints"].update(neck=[1, 2, 3]) or d,
         r"joint 'neck' is not an \[x, y\] pair of numbers"),
        ("a string", lambda d: d["joints"].update(neck=["1", 2]) or d, r"joint 'neck' is not an"),
        ("outside", lambda d: d["joints"].update(ankle_l=[700, 20]) or d,
         r"joint 'ankle_l' at \(700\.0, 20\.0\) on frame 1 is outside the 640x360 image"),
        ("negative", lambda d: d["joints"].update(wrist_r=[5, -3]) or d,
         r"joint 'wrist_r' at \(5\.0, -3\.0\) on frame 1 is outside"),
        ("bad size", lambda d: d.update(image_size=[640]) or d,
         r"'image_size' must be \[width, height\]"),
        ("frame 0", lambda d: d.update(frame=0) or d, r"'frame' must be a frame number from 1"),
        ("joints a list", lambda d: d.update(joints=[[1, 2]]) or d,
         r"'joints' must map joint names"),
    ]


@pytest.mark.parametrize("case", range(12))
def test_bad_marker_files_give_one_line_errors(tmp_path, rng, case):
    name, change, message = _bad_markers()[case]
    path = _write(tmp_path / "markers.json", change(_marker_dict(rng)))
    with pytest.raises(VidmocapError, match=message) as err:
        read_markers(path)
    text = str(err.value)
    assert text.startswith(str(path)) and "\n" not in text, name


def test_unreadable_marker_files(tmp_path):
    with pytest.raises(VidmocapError, match=r"none\.json: no such marker file"):
        read_markers(tmp_path / "none.json")
    with pytest.raises(VidmocapError, match=r"bad\.json: not JSON \(.* at line 1\)"):
        read_markers(_write(tmp_path / "bad.json", "{not json"))
    (tmp_path / "bin.json").write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(VidmocapError, match=r"bin\.json: "):
        read_markers(tmp_path / "bin.json")
    with pytest.raises(VidmocapError, match=r"none\.json: no such keyframe file"):
        read_keyframes(tmp_path / "none.json")


def test_bad_keyframes(tmp_path):
    with pytest.raises(VidmocapError, match=r"unknown joint 'hand_l'"):
        read_keyframes(_write(tmp_path / "k.json", {"image_size": [10, 10], "frame": 2,
                                                    "joints": {"hand_l": [1, 1]}}))
    with pytest.raises(VidmocapError, match=r"'keyframes' must be a list of marker sets"):
        read_keyframes(_write(tmp_path / "k.json", {"image_size": [10, 10], "keyframes": 3}))
    with pytest.raises(VidmocapError,
                       match=r"joint 'neck' at \(20\.0, 1\.0\) on frame 4 is outside"):
        read_keyframes(_write(tmp_path / "k.json", [{"image_size": [10, 10], "frame": 4,
                                                     "joints": {"neck": [20, 1]}}]))


def test_bad_tracks_files(tmp_path):
    good = {name: {"xy": [[1, 1], [2, 2]], "confidence": [1, 1]} for name in JOINTS}
    cases = [
        ({"joints": good}, r"not a tracks file"),
        ({"frames": [], "joints": good}, r"'frames' must be a non-empty list"),
        ({"frames": [1.5, 2], "joints": good}, r"'frames' must be a non-empty list"),
        ({"frames": [1, 2], "joints": {k: v for k, v in good.items() if k != "pelvis"}},
         r"joint 'pelvis' is missing"),
        ({"frames": [1, 2, 3], "joints": good}, r"joint 'head_top' has 2 points for 3 frames"),
        ({"frames": [1, 2], "joints": dict(good, neck={"xy": [[1, 1], [2, 2]], "confidence": [1]})},
         r"joint 'neck' has 1 confidences for 2 frames"),
        ({"frames": [1, 2], "joints": dict(good, neck={"xy": [[1, "a"], [2, 2]]})},
         r"joint 'neck' has malformed 'xy'"),
        ({"frames": [1, 2], "joints": good, "point_error": -0.1}, r"'point_error' must be"),
        ({"frames": [1, 2], "joints": good, "point_error": "5 px"}, r"'point_error' must be"),
    ]
    for data, message in cases:
        with pytest.raises(VidmocapError, match=message):
            read_tracks(_write(tmp_path / "t.json", data))


def test_bad_skeleton_files(tmp_path):
    with pytest.raises(VidmocapError, match=r"not a skeleton file"):
        read_skeleton(_write(tmp_path / "s.json", {"frames": [1], "joints": {}}))
    joints = {name: [[0, 0, 1]] for name in JOINTS if name != "chest"}
    with pytest.raises(VidmocapError, match=r"joint 'chest' is missing"):
        read_skeleton(_write(tmp_path / "s.json", {"frames": [1], "joints": joints,
                                                   "camera": {"focal_px": 1,
                                                              "principal_point": [0, 0]}}))


def test_a_failed_write_leaves_no_file_behind(tmp_path):
    bad = Tracks(image_size=(10, 10), fps=object(), frames=np.arange(1, 3),
                 xy=np.zeros((2, 16, 2)), confidence=np.ones((2, 16)))
    with pytest.raises(TypeError):
        write_tracks(tmp_path / "t.json", bad)
    assert list(tmp_path.iterdir()) == []
    # and an existing file is kept whole
    good = Tracks(image_size=(10, 10), fps=30.0, frames=np.arange(1, 3),
                  xy=np.zeros((2, 16, 2)), confidence=np.ones((2, 16)))
    write_tracks(tmp_path / "t.json", good)
    before = (tmp_path / "t.json").read_text()
    unserialisable = Tracks(image_size=(10, object()), fps=30.0, frames=np.arange(1, 3),
                            xy=np.zeros((2, 16, 2)), confidence=np.ones((2, 16)))
    with pytest.raises(TypeError):
        write_tracks(tmp_path / "t.json", unserialisable)
    assert (tmp_path / "t.json").read_text() == before
    assert [p.name for p in tmp_path.iterdir()] == ["t.json"]


def test_written_files_are_strict_json_numbers(tmp_path):
    tracks = Tracks(image_size=(10, 10), fps=30.0, frames=np.arange(1, 3),
                    xy=np.full((2, 16, 2), math.pi), confidence=np.full((2, 16), 0.123456789))
    write_tracks(tmp_path / "t.json", tracks)
    data = json.loads((tmp_path / "t.json").read_text())
    assert data["joints"]["neck"]["xy"][0] == [3.142, 3.142]
    assert data["joints"]["neck"]["confidence"][0] == 0.1235




@pytest.mark.parametrize("kind, data", [
    ("tracks", {"frames": [1], "joints": {n: {"xy": [[1, 1]], "confidence": ["a"]}
                                          for n in JOINTS}}),
    ("tracks", {"frames": [1], "joints": {n: {"xy": [[1, 1]], "confidence": [7.0]}
                                          for n in JOINTS}}),
    ("tracks", {"frames": [1, 1], "joints": {n: {"xy": [[1, 1], [1, 1]]} for n in JOINTS}}),
    ("skeleton", {"camera": {"focal_px": 1, "principal_point": [0, 0]},
                  "joints": {n: [[0, 0, 1]] for n in JOINTS}}),
    ("skeleton", {"frames": [1], "camera": {}, "joints": {n: [[0, 0, 1]] for n in JOINTS}}),
    ("skeleton", {"frames": [1], "camera": {"focal_px": 1, "principal_point": [0, 0]},
                  "joints": {n: [["a", 0, 1]] for n in JOINTS}}),
], ids=["confidence-not-a-number", "confidence-above-1", "repeated-frame", "skeleton-no-frames",
        "skeleton-no-focal", "skeleton-xyz-not-numbers"])
def test_more_bad_tracks_and_skeletons_are_one_line_errors(tmp_path, kind, data):
    reader = read_tracks if kind == "tracks" else read_skeleton
    with pytest.raises(VidmocapError):
        reader(_write(tmp_path / f"{kind}.json", data))


def test_writing_over_a_folder_is_a_one_line_error(tmp_path):
    (tmp_path / "tracks.json").mkdir()
    tracks = Tracks(image_size=(10, 10), fps=30.0, frames=np.arange(1, 3),
                    xy=np.zeros((2, 16, 2)), confidence=np.ones((2, 16)))
    with pytest.raises(VidmocapError):
        write_tracks(tmp_path / "tracks.json", tracks)
