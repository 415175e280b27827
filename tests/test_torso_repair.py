"""core.skeleton.torso_repair on a synthetic walk (core.sample) with a lost shoulder."""

import numpy as np
import pytest

from core.skeleton.camera import CameraSpec
from core.io.formats import Tracks
from core.sample.metrics import score_3d
from core.skeleton.reconstruct import SolveOptions
from core.skeleton.solve import solve
from core.body import JOINT_INDEX
from core.sample import look_at_camera, project, walk_motion, world_to_camera
from core.skeleton.torso_repair import fit_similarity, repair_torso, torso_outliers

FOCAL = 900.0
SIZE = (960, 540)


def _walk_with_lost_shoulder(rng):
    """A 60-frame walk facing the camera (0.5 px noise) whose right shoulder's track jumps
    below the chest on frames 21-44 (61 px, then 122 px off), at confidence 0.1: (clean xy (F, 16, 2) px,
    Tracks with the lost shoulder, camera-space truth (F, 16, 3) m)."""
    world = walk_motion(60, fps=30.0, height_m=1.75, speed_mps=1.0, heading_deg=0.0, seed=3)
    camera = look_at_camera((0.0, -6.0, 1.3), (0.0, 0.0, 0.9), focal_px=FOCAL, image_size=SIZE)
    clean = project(world, camera) + rng.normal(0.0, 0.5, (60, 16, 2))
    xy, confidence = clean.copy(), np.ones((60, 16))
    shoulder = JOINT_INDEX["shoulder_r"]
    drift = np.minimum(np.arange(25), 2) / 2.0
    xy[20:45, shoulder] += drift[:, None] * np.array([-20.0, 120.0])
    confidence[20:45, shoulder] = 0.1
    return clean, Tracks(SIZE, 30.0, np.arange(1, 61), xy, confidence), \
        world_to_camera(world, camera)


def test_similarity_is_exact_for_a_similar_figure():
    source = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 2.0], [3.0, 1.0]])
    angle, scale, shift = 0.4, 1.7, np.array([5.0, -2.0])
    rotation = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    target = scale * source @ rotation.T + shift
    carry = fit_similarity(source[:3], target[:3])
    assert carry(source[3:]) == pytest.approx(target[3:], abs=1e-9)


def test_clean_tracks_are_left_alone(rng):
    clean, _tracks, _truth = _walk_with_lost_shoulder(rng)
    assert not torso_outliers(clean, np.ones((60, 16))).any()
    assert np.array_equal(repair_torso(clean, np.ones((60, 16))), clean)


def test_a_lost_shoulder_is_put_back_and_the_body_recovered(rng):
    """Measured: the lost shoulder (114 px off on average over frames 20-44) comes back within
    2.4 px of its true image; the solve's mpjpe 212 mm without the repair, 68 mm with it,
    48 mm on the clean tracks."""
    clean, tracks, truth = _walk_with_lost_shoulder(rng)
    shoulder = JOINT_INDEX["shoulder_r"]
    repaired = repair_torso(tracks.xy, tracks.confidence)
    before = np.linalg.norm(tracks.xy[20:45, shoulder] - clean[20:45, shoulder], axis=1)
    after = np.linalg.norm(repaired[20:45, shoulder] - clean[20:45, shoulder], axis=1)
    camera = CameraSpec(focal_px=FOCAL)
    with_repair = score_3d(solve(tracks, camera=camera).xyz, truth)["mpjpe_mm"]
    without = score_3d(solve(tracks, camera=camera, options=SolveOptions(torso_repair=False)).xyz,
                       truth)["mpjpe_mm"]
    clean_tracks = Tracks(SIZE, 30.0, tracks.frames, clean, np.ones((60, 16)))
    reference = score_3d(solve(clean_tracks, camera=camera).xyz, truth)["mpjpe_mm"]
    assert before.mean() > 100.0
    assert after.max() < 5.0
    assert with_repair < 0.5 * without
    assert with_repair < reference + 35.0


def test_a_shoulder_tracked_at_no_confidence_is_taken_as_lost(rng):
    """A track that says it has no idea (confidence 0; tracks made outside vidmocap, or edited
    by hand) is repaired even where its points look plausible: a right shoulder 29 px off on
    frames 21-45, too close to the chest for the distance test. Measured: back within 1.6 px
    of its true image; the solve's mpjpe 54.4 mm with the repair, 56.1 mm without it."""
    clean, tracks, truth = _walk_with_lost_shoulder(rng)
    shoulder = JOINT_INDEX["shoulder_r"]
    xy, confidence = clean.copy(), np.ones((60, 16))
    xy[20:45, shoulder] += np.array([15.0, 25.0])
    confidence[20:45, shoulder] = 0.0
    assert not torso_outliers(xy, np.ones((60, 16)))[:, shoulder].any()
    assert torso_outliers(xy, confidence)[20:45, shoulder].all()
    repaired = repair_torso(xy, confidence)
    assert np.linalg.norm(repaired[20:45, shoulder] - clean[20:45, shoulder], axis=1).max() < 5.0
    camera = CameraSpec(focal_px=FOCAL)
    lost = Tracks(SIZE, 30.0, tracks.frames, xy, confidence)
    with_repair = score_3d(solve(lost, camera=camera).xyz, truth)["mpjpe_mm"]
    without = score_3d(solve(lost, camera=camera, options=SolveOptions(torso_repair=False)).xyz,
                       truth)["mpjpe_mm"]
    assert with_repair < without - 1.0
