"""benchmarks/e2e_jitter.py: the cached, jittered tracks and their 3D scores."""

import os

import numpy as np

from benchmarks.cases import load_case, tracks_from_ground_truth
from benchmarks.experiments.e2e_jitter import cached_tracks, solve_scores
from core.sample import render_case


def test_cached_tracks_are_tracked_once_and_jittered_by_seed(tmp_path):
    render_case(str(tmp_path / "case"), motion="walk", n_frames=6, image_size=(320, 180), seed=3)
    case = load_case(str(tmp_path / "case"))
    work = str(tmp_path / "work")
    first = cached_tracks(case, 0, 1.0, work)
    path = os.path.join(work, "tracks", "case.seed0.sigma1.pkl")
    assert os.path.isfile(path)
    stamp = os.path.getmtime(path)
    again = cached_tracks(case, 0, 1.0, work)
    assert os.path.getmtime(path) == stamp
    np.testing.assert_array_equal(again.xy, first.xy)
    np.testing.assert_array_equal(again.confidence, first.confidence)
    assert list(again.frames) == list(first.frames) and again.image_size == first.image_size
    # seed 0 starts from the markers as given, seed 1 from markers moved by ~1 px
    np.testing.assert_allclose(first.xy[0], case.markers.xy, atol=1e-9)
    jittered = cached_tracks(case, 1, 1.0, work)
    offset = np.linalg.norm(jittered.xy[0] - case.markers.xy, axis=1)
    assert 0.2 < offset.mean() < 3.0


def test_solve_scores_of_the_true_2d_are_small(tmp_path):
    render_case(str(tmp_path / "case"), motion="walk", n_frames=30, image_size=(640, 360),
                seed=3)
    case = load_case(str(tmp_path / "case"))
    mpjpe, pa_mpjpe = solve_scores(case, tracks_from_ground_truth(case), None)
    assert 0.0 < pa_mpjpe <= mpjpe < 120.0
