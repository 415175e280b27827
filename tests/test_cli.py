"""The command line: every bad input exits 2 with one line naming the problem and writes nothing;
a good run writes its files; the core imports without Blender."""

import json
import os
import subprocess
import sys

import pytest

from core.cli.main import main
from core.io.formats import read_tracks
from core.sample import render_case


@pytest.fixture(scope="module")
def case(tmp_path_factory):
    return render_case(tmp_path_factory.mktemp("case"), n_frames=12, image_size=(320, 180), seed=5)


def _markers(case):
    return json.loads(open(case.markers_path).read())


def _run(capsys, argv):
    code = main([str(a) for a in argv])
    err = capsys.readouterr().err.strip().splitlines()
    return code, err


def _bad_marker_file(tmp_path, data):
    path = tmp_path / "bad_markers.json"
    path.write_text(json.dumps(data) if not isinstance(data, str) else data)
    return path


def _expect_error(capsys, tmp_path, argv, message):
    out = tmp_path / "out" / "tracks.json"
    code, err = _run(capsys, list(argv) + ["--out", out])
    assert code == 2
    assert len(err) == 1 and err[0].startswith("vidmocap: error: "), err
    assert message in err[0], err[0]
    assert not out.exists()
    assert not (tmp_path / "out").exists() or not list((tmp_path / "out").iterdir())


def test_missing_clip(capsys, tmp_path, case):
    _expect_error(capsys, tmp_path, ["track", tmp_path / "nothere.mp4", "--markers",
                                     case.markers_path], "nothere.mp4: no such clip")


def test_unreadable_clip(capsys, tmp_path, case):
    clip = tmp_path / "clip.mp4"
    clip.write_text("not a movie")
    _expect_error(capsys, tmp_path, ["track", clip, "--markers", case.markers_path],
                  "clip.mp4: not a readable movie or image sequence")


def test_missing_marker_file(capsys, tmp_path, case):
    _expect_error(capsys, tmp_path, ["track", case.clip_path, "--markers", tmp_path / "no.json"],
                  "no.json: no such marker file")


@pytest.mark.parametrize("change, message", [
    (lambda m: "{broken", "bad_markers.json: not JSON"),
    (lambda m: {"frames": [1], "joints": {}}, "bad_markers.json: not a marker file"),
    (lambda m: [m], "bad_markers.json: not a marker file"),
    (lambda m: dict(m, joints=dict(m["joints"], tail=[1, 1])), "unknown joint 'tail'"),
    (lambda m: dict(m, joints={k: v for k, v in m["joints"].items() if k != "elbow_l"}),
     "joint 'elbow_l' is missing"),
    (lambda m: dict(m, joints=dict(m["joints"], knee_l=[400.0, 90.0])),
     "joint 'knee_l' at (400.0, 90.0) on frame 1 is outside the 320x180 image"),
    (lambda m: dict(m, image_size=[640, 360]),
     "image_size 640x360 does not match the clip's 320x180"),
], ids=["not-json", "tracks-not-markers", "list", "unknown-joint", "missing-joint", "outside",
        "size-mismatch"])
def test_bad_marker_files(capsys, tmp_path, case, change, message):
    markers = _bad_marker_file(tmp_path, change(_markers(case)))
    _expect_error(capsys, tmp_path, ["track", case.clip_path, "--markers", markers], message)


@pytest.mark.parametrize("frames, message", [
    ("5:3", "--frames 5:3: the frame range is empty"),
    ("1:40", "frame range 1:40 is empty or outside the clip's frames 1:12"),
    ("20:", "frame range 20:12 is empty or outside"),
    ("x:y", "--frames 'x:y': expected A:B"),
    ("3:8", "marked on frame 1, but tracking starts on frame 3"),
])
def test_bad_frame_ranges(capsys, tmp_path, case, frames, message):
    _expect_error(capsys, tmp_path, ["track", case.clip_path, "--markers", case.markers_path,
                                     "--frames", frames], message)


def test_bad_keyframes(capsys, tmp_path, case):
    keys = tmp_path / "keys.json"
    keys.write_text(json.dumps({"image_size": [320, 180], "frame": 6,
                                "joints": {"wrist_r": [330.0, 10.0]}}))
    _expect_error(capsys, tmp_path, ["track", case.clip_path, "--markers", case.markers_path,
                                     "--keyframes", keys],
                  "joint 'wrist_r' at (330.0, 10.0) on frame 6 is outside the 320x180 image")


def test_a_good_run_writes_tracks(capsys, tmp_path, case):
    out = tmp_path / "tracks.json"
    code, err = _run(capsys, ["track", case.clip_path, "--markers", case.markers_path,
                              "--out", out, "--frames", "1:8"])
    assert code == 0
    assert any("track" in line for line in err)  # the progress bar went to stderr
    tracks = read_tracks(out)
    assert tracks.frames.tolist() == list(range(1, 9)) and tracks.image_size == (320, 180)
    assert abs(tracks.xy[0] - case.xy[0]).max() < 1e-2  # frame one is the markers


def test_the_command_exits_2_in_a_subprocess(tmp_path, case):
    out = tmp_path / "tracks.json"
    run = subprocess.run([sys.executable, "-m", "core", "track", str(tmp_path / "none.mp4"),
                          "--markers", case.markers_path, "--out", str(out)],
                         capture_output=True, text=True, cwd=_repo(), timeout=120)
    assert run.returncode == 2
    assert run.stderr.strip().splitlines() == [f"vidmocap: error: {tmp_path / 'none.mp4'}: "
                                               "no such clip"]
    assert not out.exists()


def _repo():
    return os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_core_imports_without_blender():
    code = ("import importlib, pkgutil, sys\n"
            "sys.modules['bpy'] = None\n"  # makes `import bpy` raise ImportError
            "sys.modules['mathutils'] = None\n"
            "import core, core.cli.main, core.io.formats, core.io.video\n"
            "for module in pkgutil.walk_packages(core.__path__, 'core.'):\n"
            "    if module.name != 'core.__main__':\n"
            "        importlib.import_module(module.name)\n"
            "core.cli.main.build_parser()\n"
            "print('ok')\n")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=_repo(), timeout=120)
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip() == "ok"


def test_demo_writes_everything(capsys, tmp_path):
    code = main(["demo", "--out-dir", str(tmp_path / "demo"), "--frames", "6"])
    out = capsys.readouterr().out
    assert code == 0
    for name in ("sample/clip.mp4", "sample/markers.json", "sample/gt.json", "tracks.json",
                 "overlay.mp4", "contact_sheet.png"):
        assert (tmp_path / "demo" / name).is_file(), name
        assert str(tmp_path / "demo" / name) in out
    assert "pck20" in out
    assert read_tracks(tmp_path / "demo" / "tracks.json").frames.tolist() == list(range(1, 7))


def test_demo_rejects_a_too_short_sample(capsys, tmp_path):
    code, err = _run(capsys, ["demo", "--out-dir", tmp_path / "d", "--frames", "1"])
    assert code == 2 and err == ["vidmocap: error: --frames 1: the sample needs at least 2 frames"]
    assert not (tmp_path / "d").exists()


def test_demo_out_dir_that_is_a_file(capsys, tmp_path):
    blocker = tmp_path / "taken"
    blocker.write_text("a file, not a folder")
    code, err = _run(capsys, ["demo", "--out-dir", blocker, "--frames", "4"])
    assert code == 2 and len(err) == 1
    assert err[0] == f"vidmocap: error: {blocker}: --out-dir names a file, not a folder"


def test_demo_scores_a_reconstruction_against_the_samples_truth(case, capsys):
    """score_skeleton: the sample's own camera-space truth scores 0 mm; the truth with the
    right wrist moved 100 mm along x on frames 3-12 scores 100 x 10 / (12 x 16) mm mpjpe; the
    summary prints both scores."""
    import numpy as np

    from core.cli import demo as cli_demo
    from core.io.formats import Skeleton3D
    from core.body import JOINT_INDEX

    result = cli_demo.DemoResult(out_dir="unused", sample=case)
    frames = case.frames.copy()
    xyz = case.xyz_cam.copy()
    cli_demo.score_skeleton(result, Skeleton3D(frames, xyz, 900.0, np.zeros(2)))
    assert result.scores_3d["mpjpe_mm"] == pytest.approx(0.0, abs=1e-9)
    xyz[2:, JOINT_INDEX["wrist_r"], 0] += 0.1
    cli_demo.score_skeleton(result, Skeleton3D(frames, xyz, 900.0, np.zeros(2)))
    assert result.scores_3d["mpjpe_mm"] == pytest.approx(100.0 * 10 / (12 * 16), rel=1e-9)
    result.tracks = case.truth_tracks()
    result.files["sample clip"] = case.clip_path
    cli_demo.score_tracks(result)
    cli_demo.print_summary(result)
    out = capsys.readouterr().out
    assert "pck20 1.000" in out and "mpjpe 5 mm" in out
