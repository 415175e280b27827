"""One clip, one focal length: the command line's path (core.tracks.tracker + core.skeleton.reconstruct) and the
headless Blender batch (vidmocap_addon.pipeline.convert) estimate the same focal length.

Blender keeps its markers as float32 normalised coordinates; the command line holds its
markers at that precision (core.tracks.tracker.marker_precision), since the tracker's choices can turn on a
hundred-thousandth of a pixel (bench walk: 3e-5 px in the frame-one markers moved the tracks by
45 px and the estimated focal from 804 to 689 px); and the command line solves its tracks at
the precision they are stored at (core.tracks.tracker.stored_precision), as the batch solves what it
reads back from its markers."""

import numpy as np
import pytest

import bpy

import vidmocap_addon  # noqa: E402
from core import sample as synthetic  # noqa: E402
from core.io.formats import read_markers  # noqa: E402
from core.skeleton.solve import solve  # noqa: E402
from core.tracks.tracker import marker_precision, stored_precision, track_clip  # noqa: E402
from core.io.video import open_video  # noqa: E402
from vidmocap_addon import clip_data, pipeline  # noqa: E402

N_FRAMES = 20
SIZE = (320, 180)


@pytest.fixture(scope="module")
def case(tmp_path_factory):
    out = tmp_path_factory.mktemp("walk")
    synthetic.render_case(str(out), motion="walk", n_frames=N_FRAMES, image_size=SIZE, seed=5)
    return out


@pytest.fixture(scope="module")
def addon():
    vidmocap_addon.register()
    yield
    vidmocap_addon.unregister()


def test_marker_precision_is_blenders(rng):
    xy = rng.uniform(0.0, 300.0, (16, 2))
    held = marker_precision(xy, SIZE)
    # what a Blender marker stores (float32 co) read back as pixels
    stored = clip_data.pixels_from_co(clip_data.co_from_pixels(xy, SIZE).astype(np.float32), SIZE)
    np.testing.assert_array_equal(held, stored)
    # held twice: unchanged
    np.testing.assert_array_equal(marker_precision(held, SIZE), held)
    assert 0 < np.abs(held - xy).max() < 1e-3


def test_command_line_and_blender_batch_estimate_the_same_focal(case, addon, tmp_path):
    clip_path, markers_path = str(case / "clip.mp4"), str(case / "markers.json")
    # what `python -m core run` tracks and solves (core.cli.solve.run_command)
    markers = read_markers(markers_path)
    markers.xy = marker_precision(markers.xy, markers.image_size)
    tracks = stored_precision(track_clip(open_video(clip_path), markers))
    core_skeleton = solve(tracks, camera=None, height_m=1.75)
    summary = pipeline.convert(bpy.context, clip_path, markers_path, str(tmp_path / "out.blend"),
                               height_m=1.75, foot_contact=False)
    # the batch solves what it reads back from Blender's markers and its tracking state (the
    # landmark model's 3D included): the same numbers, the same focal and the same skeleton
    assert summary["focal_px"] == core_skeleton.focal_px
    assert (tracks.model_xyz is None) == (clip_data.read_tracks(
        bpy.data.movieclips[0]).model_xyz is None)
    np.testing.assert_allclose(summary["skeleton"].xyz, core_skeleton.xyz, atol=1e-4)
