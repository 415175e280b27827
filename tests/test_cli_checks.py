"""What a new user meets on the command line: every option and output path is checked before any
work (one line, exit 2, nothing created, no progress bar), a garbage movie gets our line and no
FFmpeg chatter, the first image of a numbered sequence is the sequence, --frames is explained,
commands end with a summary, and written files follow the umask."""

import json
import os
import shutil
import stat
import subprocess
import sys

import numpy as np
import pytest

from core.cli import main as cli
from core.errors import VidmocapError
from core.io.formats import read_tracks
from core.body import HEIGHT_RANGE_M, check_height
from core.sample import render_case
from core.io.video import numbered_sequence, open_video

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.fixture(scope="module")
def case(tmp_path_factory):
    return render_case(tmp_path_factory.mktemp("case"), n_frames=12, image_size=(320, 180),
                       seed=5)


@pytest.fixture(scope="module")
def sequence(tmp_path_factory):
    return render_case(tmp_path_factory.mktemp("seq"), n_frames=8, image_size=(320, 180), seed=5,
                       image_sequence=True)


def _core(*argv, cwd=REPO):
    """Run ``python -m core ARGV`` in a subprocess: (exit code, stdout, stderr lines)."""
    run = subprocess.run([sys.executable, "-m", "core", *map(str, argv)], capture_output=True,
                         text=True, cwd=cwd, timeout=300)
    return run.returncode, run.stdout, run.stderr.strip().splitlines()


def _refused(argv, message, *, absent=()):
    code, out, err = _core(*argv)
    assert code == 2, (code, err)
    assert len(err) == 1 and err[0].startswith("vidmocap: error: "), err
    assert message in err[0], err[0]
    assert out == ""
    for path in absent:
        assert not os.path.exists(path), path


# --- 1, 2: options and output paths before any work ---------------------------------------------

@pytest.mark.parametrize("extra, message", [
    (["--focal-mm", "35"], "a focal length in mm needs the sensor width in mm too"),
    (["--sensor-mm", "36"], "a focal length in mm needs the sensor width in mm too"),
    (["--height", "10"], "height 10.0 m: expected a standing height between 0.5 and 2.5 m"),
    (["--height", "nan"], "expected a standing height"),
    (["--focal-px", "-5"], "--focal-px -5.0: the focal length must be a positive number"),
    (["--focal-px", "inf"], "--focal-px inf: the focal length must be a positive number"),
    (["--focal-mm", "35", "--sensor-mm", "0"], "--sensor-mm 0.0: the sensor width must be"),
    (["--frames", "0:4"], "--frames 0:4: frames are numbered from 1"),
    (["--frames", "3:8"], "marked on frame 1, but tracking starts on frame 3"),
    (["--frames", "1:1"], "frames 1:1 are one frame"),
    (["--height"], "run: argument --height: expected one argument"),
], ids=["mm-without-sensor", "sensor-without-mm", "height-10", "height-nan", "negative-focal",
        "infinite-focal", "zero-sensor", "frame-0", "frames-off-the-markers", "one-frame",
        "height-without-value"])
def test_run_checks_every_option_before_tracking(tmp_path, case, extra, message):
    out_dir = tmp_path / "out"
    _refused(["run", case.clip_path, "--markers", case.markers_path, "--out-dir", out_dir, *extra],
             message, absent=[out_dir])


def test_track_checks_its_output_before_tracking(tmp_path, case):
    blocker = tmp_path / "blocker"
    blocker.write_text("a file")
    _refused(["track", case.clip_path, "--markers", case.markers_path,
              "--out", blocker / "t.json"],
             f"{blocker / 't.json'}: cannot write ({blocker} is not a folder)")
    _refused(["track", case.clip_path, "--markers", case.markers_path, "--out", tmp_path],
             f"{tmp_path}: --out names a folder, not a file")


@pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="needs Linux's /proc")
def test_track_to_an_unwritable_place_fails_before_tracking(case):
    _refused(["track", case.clip_path, "--markers", case.markers_path,
              "--out", "/proc/nope/t.json"], "/proc/nope/t.json: cannot write in /proc")


def test_solve_checks_the_bvh_path_before_solving(tmp_path, case):
    blocker = tmp_path / "blocker"
    blocker.write_text("a file")
    tracks = tmp_path / "tracks.json"
    tracks.write_text(json.dumps({"frames": [1], "joints": {}}))
    skeleton = tmp_path / "skeleton.json"
    _refused(["solve", tracks, "--out", skeleton, "--bvh", blocker / "x.bvh"],
             f"{blocker / 'x.bvh'}: cannot write", absent=[skeleton])


@pytest.mark.parametrize("kind", ["file", "under-a-file", "proc"])
def test_a_bad_out_dir_is_one_line_and_exit_2(tmp_path, case, kind):
    blocker = tmp_path / "blocker"
    blocker.write_text("a file")
    if kind == "proc" and not os.path.isdir("/proc/self"):
        pytest.skip("needs Linux's /proc")
    out_dir, message = {
        "file": (blocker, f"{blocker}: --out-dir names a file, not a folder"),
        "under-a-file": (blocker / "d", f"{blocker / 'd'}: cannot write ({blocker} is not a "
                                        "folder)"),
        "proc": ("/proc/nope/d", "/proc/nope/d: cannot write in /proc"),
    }[kind]
    for command in (["run", case.clip_path, "--markers", case.markers_path], ["demo"]):
        _refused([*command, "--out-dir", out_dir], message)
    assert blocker.read_text() == "a file"


def test_run_checks_each_file_it_will_write(tmp_path, case):
    (tmp_path / "skeleton.bvh").mkdir()
    _refused(["run", case.clip_path, "--markers", case.markers_path, "--out-dir", tmp_path],
             f"{tmp_path / 'skeleton.bvh'}: a folder where run writes its skeleton.bvh",
             absent=[tmp_path / "tracks.json"])


def test_argparse_errors_are_one_line_too(case):
    _refused(["track", case.clip_path], "python -m core track: the following arguments are "
                                        "required: --markers, --out")
    _refused(["nope"], "python -m core: argument command: invalid choice: 'nope'")


# --- 3: FFmpeg's own lines ----------------------------------------------------------------------

@pytest.mark.parametrize("content", [b"", b"garbage, not a movie", bytes(range(256)) * 20],
                         ids=["empty", "text", "bytes"])
def test_a_broken_movie_gets_our_line_only(tmp_path, case, content):
    clip = tmp_path / "clip.mp4"
    clip.write_bytes(content)
    code, _out, err = _core("track", clip, "--markers", case.markers_path,
                            "--out", tmp_path / "t.json")
    assert code == 2
    assert err == [f"vidmocap: error: {clip}: not a readable movie or image sequence"]


# --- 7: the first image of a numbered sequence --------------------------------------------------

def test_the_first_image_opens_the_whole_sequence(sequence):
    first = os.path.join(sequence.clip_path, "00001.png")
    source = open_video(first)
    assert source.frame_count == 8 and source.size == (320, 180)
    assert np.array_equal(source.read(5), open_video(sequence.clip_path).read(5))
    later = open_video(os.path.join(sequence.clip_path, "00003.png"))
    assert later.frame_count == 6  # 00003 is its frame 1, as in Blender's Clip Editor
    assert np.array_equal(later.read(1), source.read(3))


def test_a_sequence_ends_at_the_first_missing_number(tmp_path, sequence):
    folder = tmp_path / "frames"
    shutil.copytree(sequence.clip_path, folder)
    os.remove(folder / "00006.png")
    assert [os.path.basename(p) for p in numbered_sequence(str(folder / "00002.png"))] == [
        "00002.png", "00003.png", "00004.png", "00005.png"]
    # unpadded numbers run on past their digit count: 8.png, 9.png, 10.png
    for number in (8, 9, 10):
        shutil.copy(folder / "00001.png", tmp_path / f"{number}.png")
    assert len(numbered_sequence(str(tmp_path / "8.png"))) == 3


def test_one_image_is_refused_not_tracked(tmp_path, sequence, case):
    lone = tmp_path / "still.png"
    shutil.copy(os.path.join(sequence.clip_path, "00001.png"), lone)
    last = os.path.join(sequence.clip_path, "00008.png")
    for image in (lone, last):
        with pytest.raises(VidmocapError, match="one image, not a clip"):
            open_video(image)
    out = tmp_path / "t.json"
    _refused(["track", last, "--markers", sequence.markers_path, "--out", out],
             "00008.png: one image, not a clip", absent=[out])


def test_track_from_the_first_image_tracks_every_frame(capsys, tmp_path, sequence):
    out = tmp_path / "t.json"
    code = cli.main(["track", os.path.join(sequence.clip_path, "00001.png"),
                     "--markers", sequence.markers_path, "--out", str(out)])
    assert code == 0
    assert read_tracks(str(out)).frames.tolist() == list(range(1, 9))
    assert "frames 1-8 (8 frames" in capsys.readouterr().out


# --- 7, 8: what --help says ---------------------------------------------------------------------

@pytest.mark.parametrize("command", ["track", "run"])
def test_help_explains_the_clip_and_the_frame_range(command):
    code, out, _err = _core(command, "--help")
    assert code == 0
    text = " ".join(out.split())
    assert "--frames" in text and "the markers must be marked on frame A" in text
    assert "first image of a numbered sequence" in text and "Blender's Clip Editor" in text


# --- 8, 10: run's --frames and the summaries ----------------------------------------------------

def test_run_with_frames_writes_its_files_and_a_summary(capsys, tmp_path, case):
    out_dir = tmp_path / "out"
    code = cli.main(["run", case.clip_path, "--markers", case.markers_path,
                     "--out-dir", str(out_dir), "--frames", ":9", "--focal-px", "300"])
    assert code == 0
    out = capsys.readouterr().out.splitlines()
    written = [str(out_dir / name) for name in ("tracks.json", "skeleton.json", "skeleton.bvh")]
    assert out[0] == "run: wrote " + ", ".join(written)
    assert out[1] == "  frames 1-9 (9 frames, 30 fps)"
    assert out[2].startswith("  joint-frames below confidence 0.3: ")
    assert out[2].endswith(" of 144 (" + out[2].split("(")[1])
    assert out[3] == "  focal length 300 px, given (--focal-px 300)"
    assert read_tracks(written[0]).frames.tolist() == list(range(1, 10))


def test_the_summary_counts_the_lost_joint_frames(capsys):
    from core.cli.common import print_summary
    from core.io.formats import Tracks

    confidence = np.ones((4, 16))
    confidence[1, :3] = 0.1
    confidence[2, 5] = np.nan
    tracks = Tracks((64, 48), 25.0, np.arange(3, 7), np.zeros((4, 16, 2)), confidence)
    print_summary("track", ["a.json"], tracks)
    assert capsys.readouterr().out.splitlines() == [
        "track: wrote a.json", "  frames 3-6 (4 frames, 25 fps)",
        "  joint-frames below confidence 0.3: 4 of 64 (6.2 %)"]


# --- 12: file modes -----------------------------------------------------------------------------

@pytest.mark.parametrize("umask", [0o022, 0o027, 0o002])
def test_written_files_follow_the_umask(tmp_path, case, umask):
    from core.retarget.bvh import write_bvh
    from core.io.formats import Skeleton3D, write_tracks
    from core.io.overlay import write_contact_sheet, write_overlay_video
    from core.tracks.tracker import track_clip
    from core.io.formats import read_markers

    tracks = track_clip(open_video(case.clip_path), read_markers(case.markers_path), last=3)
    skeleton = Skeleton3D(tracks.frames, case.xyz_cam[:3], 300.0, np.array([159.5, 89.5]))
    before = os.umask(umask)
    try:
        write_tracks(tmp_path / "tracks.json", tracks)
        write_bvh(tmp_path / "skeleton.bvh", skeleton, fps=30.0)
        write_overlay_video(case.clip_path, tracks, tmp_path / "overlay.mp4")
        write_contact_sheet(case.clip_path, tracks, tmp_path / "sheet.png")
    finally:
        os.umask(before)
    for name in ("tracks.json", "skeleton.bvh", "overlay.mp4", "sheet.png"):
        assert stat.S_IMODE(os.stat(tmp_path / name).st_mode) == 0o666 & ~umask, name


# --- 15: one height limit -----------------------------------------------------------------------

def test_one_height_limit():
    low, high = HEIGHT_RANGE_M
    check_height(low)
    check_height(high)
    for bad in (low - 0.01, high + 0.01, float("nan"), float("inf")):
        with pytest.raises(VidmocapError, match="expected a standing height between"):
            check_height(bad)
