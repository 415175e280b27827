"""``blender -b -c vidmocap run CLIP ... --tracks tracks.json``: the .blend from given core tracks
(as the batch command passes them) instead of tracking the clip again."""

import json

import numpy as np
import pytest

import bpy

import vidmocap_addon  # noqa: E402
from vidmocap_addon import cli, clip_data  # noqa: E402


@pytest.fixture(scope="module")
def addon():
    vidmocap_addon.register()
    yield
    vidmocap_addon.unregister()


def test_run_with_given_tracks_keys_those_tracks(addon, tmp_path, capsys):
    from core.io.formats import read_markers, read_tracks, write_tracks
    from core.sample import render_case
    from core.tracks.tracker import track_clip
    from core.io.video import open_video

    case = render_case(str(tmp_path / "walk"), motion="walk", n_frames=8, image_size=(256, 144),
                       seed=5)
    tracks = track_clip(open_video(case.clip_path), read_markers(case.markers_path))
    # moved by a known offset, so the .blend can only hold them if they were used
    tracks.xy[1:] += 2.0
    path = tmp_path / "tracks.json"
    write_tracks(str(path), tracks)
    focal = json.loads((tmp_path / "walk" / "gt.json").read_text())["camera"]["focal_px"]
    code = cli.main(["run", case.clip_path, "--markers", case.markers_path, "--tracks", str(path),
                     "--out", str(tmp_path / "walk.blend"), "--focal-px", str(focal)])
    assert code == 0, capsys.readouterr().out
    keyed = clip_data.read_tracks(bpy.data.movieclips["walk"])
    np.testing.assert_array_equal(keyed.frames, tracks.frames)
    np.testing.assert_allclose(keyed.xy, read_tracks(str(path)).xy, atol=1e-3)


def test_tracks_of_another_size_fail_with_one_line(addon, tmp_path, capsys):
    from core.io.formats import Tracks, write_tracks
    from core.sample import render_case

    case = render_case(str(tmp_path / "walk"), motion="walk", n_frames=4, image_size=(256, 144),
                       seed=5)
    write_tracks(str(tmp_path / "t.json"), Tracks(image_size=(640, 360), fps=30.0,
                                                  frames=np.arange(1, 5),
                                                  xy=np.zeros((4, 16, 2)),
                                                  confidence=np.ones((4, 16))))
    code = cli.main(["run", case.clip_path, "--markers", case.markers_path, "--tracks",
                     str(tmp_path / "t.json"), "--out", str(tmp_path / "walk.blend")])
    out = capsys.readouterr().out
    assert code == 1 and "tracks of a 640x360 clip, the clip is 256x144" in out
    assert not (tmp_path / "walk.blend").exists()
