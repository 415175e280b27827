"""`python -m core solve`: a good solve writes skeleton.json (and a BVH) and reports an estimated
focal length; degenerate tracks and a doubly given camera exit 2 with one line and write nothing."""

import numpy as np
import pytest

from core.cli.main import main
from core.io.formats import Tracks, read_skeleton, write_tracks
from core.body import JOINT_INDEX
from core.sample import look_at_camera, project, walk_motion

SIZE = (960, 540)
FOCAL = 900.0


def _walk_tracks(path, frames=20, collinear_key=False):
    world = walk_motion(frames, fps=30.0, height_m=1.75, speed_mps=1.0, seed=3)
    camera = look_at_camera((0.0, -6.0, 1.3), (0.0, 0.0, 0.9), focal_px=FOCAL, image_size=SIZE)
    xy = project(world, camera)
    if collinear_key:
        shoulders = xy[0, [JOINT_INDEX["shoulder_l"], JOINT_INDEX["shoulder_r"]]]
        xy[0, JOINT_INDEX["chest"]] = shoulders.mean(axis=0)
    write_tracks(path, Tracks(SIZE, 30.0, np.arange(1, frames + 1), xy, np.ones((frames, 16))))
    return path


def _run(capsys, argv, *, stream="err"):
    code = main([str(a) for a in argv])
    return code, getattr(capsys.readouterr(), stream).strip().splitlines()


def test_a_good_solve_writes_the_skeleton_and_the_bvh(capsys, tmp_path):
    tracks = _walk_tracks(tmp_path / "tracks.json")
    out, bvh = tmp_path / "skeleton.json", tmp_path / "walk.bvh"
    code, _err = _run(capsys, ["solve", tracks, "--out", out, "--bvh", bvh, "--focal-px", FOCAL,
                               "--height", 1.75])
    assert code == 0
    skeleton = read_skeleton(str(out))
    assert skeleton.xyz.shape == (20, 16, 3)
    assert skeleton.focal_px == FOCAL
    assert bvh.read_text().startswith("HIERARCHY")


def test_an_estimated_focal_length_is_reported(capsys, tmp_path):
    tracks = _walk_tracks(tmp_path / "tracks.json")
    code, out = _run(capsys, ["solve", tracks, "--out", tmp_path / "skeleton.json"],
                     stream="out")
    assert code == 0
    reported = [line for line in out if line.startswith("  focal length ")]
    assert len(reported) == 1
    assert any(source in reported[0] for source in
               ("estimated (upright figure)", "estimated (bone lengths)", "fallback (50 mm)"))


@pytest.mark.parametrize("argv_extra, collinear, message", [
    (["--focal-px", "900"], True, "collinear"),
    (["--focal-px", "900", "--focal-mm", "35", "--sensor-mm", "36"], False, "not both"),
])
def test_bad_input_exits_2_with_one_line_and_no_output(capsys, tmp_path, argv_extra, collinear,
                                                       message):
    tracks = _walk_tracks(tmp_path / "tracks.json", collinear_key=collinear)
    out = tmp_path / "skeleton.json"
    code, err = _run(capsys, ["solve", tracks, "--out", out] + argv_extra)
    assert code == 2
    assert len(err) == 1 and err[0].startswith("vidmocap: error: "), err
    assert message in err[0]
    assert not out.exists()
