"""Known-answer tests of the morph-block similarity (equations 3-5) and search (figure 4)."""

import cv2
import numpy as np
import pytest

from core.tracks.morph_block import (BlockModel, BlockShape, block_difference, block_grids,
                              region_weights, sample_block, search_free_block, similarity)
from core.tracks.search_path import ring_offsets, ring_search, rings_up_to
from core.tracks.sibling_search import search_anchored_block


def textured_image(rng, size=(200, 240)):
    """A smooth random colour texture, float32 (H, W, 3) in 0..255."""
    noise = rng.uniform(0, 255, size=(size[0] // 4, size[1] // 4, 3)).astype(np.float32)
    image = cv2.resize(noise, (size[1], size[0]), interpolation=cv2.INTER_CUBIC)
    return cv2.GaussianBlur(image, (0, 0), 1.5)


def warp_similarity(image, centre, angle_deg, scale, shift):
    """Rotate by angle (counter-clockwise on screen, OpenCV convention) and scale about centre,
    then shift; returns the warped image and the 2x3 matrix mapping old pixels to new."""
    matrix = cv2.getRotationMatrix2D(tuple(map(float, centre)), angle_deg, scale)
    matrix[:, 2] += shift
    h, w = image.shape[:2]
    return cv2.warpAffine(image, matrix, (w, h), flags=cv2.INTER_CUBIC,
                          borderMode=cv2.BORDER_REFLECT), matrix


def test_region_weights_follow_equation_5():
    w = region_weights(9, 5, 3.0, 1.0)
    # centre rows: i * 9/8 in [9/4, 27/4] -> i in 2..6; centre columns: j * 5/4 in [1.25, 3.75] -> 1..3
    expected = np.ones((9, 5))
    expected[2:7, 1:4] = 3.0
    np.testing.assert_array_equal(w, expected)


def test_block_difference_and_similarity_by_hand():
    template = np.zeros((2, 2, 3), np.float32)
    sample = np.zeros((1, 2, 2, 3), np.float32)
    sample[0, 0, 0] = (10, 20, 30)  # B, G, R of one sub-pixel
    weights = np.array([[2.0, 1.0], [1.0, 1.0]], np.float32)
    channels = np.array([0.5, 1.0, 2.0], np.float32)  # B, G, R
    # diff_00 = 0.5*10 + 1*20 + 2*30 = 85; D = 2*85 / (2+1+1+1) = 34; S = 1/34
    d = block_difference(template, sample, weights, channels)
    assert d[0] == pytest.approx(34.0)
    assert similarity(d)[0] == pytest.approx(1.0 / 34.0)


def test_zero_mean_difference_ignores_a_uniform_colour_shift(rng):
    template = rng.uniform(0, 200, (6, 4, 3)).astype(np.float32)
    shifted = (template + np.float32([15, -10, 25]))[None]
    weights = region_weights(6, 4, 2.0, 1.0)
    channels = np.ones(3, np.float32)
    assert block_difference(template, shifted, weights, channels, 1.0)[0] == pytest.approx(0, abs=1e-3)
    assert block_difference(template, shifted, weights, channels, 0.0)[0] == pytest.approx(50.0, rel=1e-4)


def test_grid_runs_from_anchor_along_theta():
    shape = BlockShape(rows=5, cols=3, extension=0.25)
    mx, my = block_grids([[10.0, 20.0]], np.pi / 2, 8.0, 4.0, shape)
    # theta = 90 deg: the middle line runs down (+y); the last row sits at 1.25 m = 10 px
    assert mx.shape == (5, 3)
    np.testing.assert_allclose(mx[:, 1], 10.0, atol=1e-5)
    np.testing.assert_allclose(my[:, 1], np.linspace(20, 30, 5), atol=1e-5)
    # columns run across: v = (-sin, cos) = (-1, 0): from x = 12 to x = 8
    np.testing.assert_allclose(mx[0], [12.0, 10.0, 8.0], atol=1e-5)


def test_ring_offsets_are_square_rings():
    assert ring_offsets(0).tolist() == [[0, 0]]
    for r in (1, 2, 3):
        ring = ring_offsets(r)
        assert len(ring) == 8 * r
        assert np.all(np.abs(ring).max(axis=1) == r)
        assert len({tuple(p) for p in ring}) == 8 * r


def test_ring_search_stops_after_a_ring_without_improvement():
    target = np.array([3.3, -1.7])
    calls = []

    def cost_fn(points, level):
        calls.append((level, len(points)))
        return np.hypot(*(points - target).T), None

    result = ring_search(cost_fn, (0.0, 0.0), step=1.0, max_rings=20, min_rings=1, final_step=0.1)
    np.testing.assert_allclose(result.point, target, atol=0.07)
    # the coarse walk reaches ring 3 (best) and stops after ring 4 brings nothing better
    assert result.rings == 4


@pytest.mark.parametrize("target", [(3.3, -1.7), (0.4, 0.2), (1.6, 0.9), (30.0, 2.0)])
def test_independent_ring_search_batches_calls_with_the_same_result(target):
    """Evaluating ring min_rings + 1 in the first call changes nothing but the call count."""
    target = np.array(target)
    results, calls = [], []
    for independent in (False, True):
        log = []

        def cost_fn(points, level):
            log.append(len(points))
            return np.hypot(*(points - target).T), points.copy()

        results.append(ring_search(cost_fn, (0.0, 0.0), step=1.0, max_rings=6, min_rings=2,
                                   final_step=0.1, refine_rings=1, independent=independent))
        calls.append(log)
    plain, batched = results
    np.testing.assert_array_equal(plain.point, batched.point)
    np.testing.assert_array_equal(plain.extra, batched.extra)
    assert (plain.cost, plain.evaluated, plain.rings) == (batched.cost, batched.evaluated,
                                                          batched.rings)
    assert len(calls[1]) == len(calls[0]) - 1 and calls[1][0] == 49


@pytest.mark.parametrize("angle_deg, scale, shift", [
    (0.0, 1.0, (3.4, -2.3)),
    (8.0, 1.0, (1.2, 0.7)),
    (-5.0, 1.08, (-2.6, 1.9)),
])
def test_free_block_recovers_translation_rotation_scale(rng, angle_deg, scale, shift):
    image = textured_image(rng)
    anchor = np.array([110.0, 70.0])
    theta, length, ratio = np.radians(75.0), 36.0, 0.6
    shape = BlockShape(rows=14, cols=8, extension=0.0, centre_weight=2.0, margin_weight=1.0)
    model = BlockModel(shape, sample_block(image, anchor, theta, length, ratio * length, shape),
                       anchor_share=1.0)
    moved, matrix = warp_similarity(image, (120.0, 100.0), angle_deg, scale, shift)
    true_anchor = matrix[:, :2] @ anchor + matrix[:, 2]
    # OpenCV's positive angle turns counter-clockwise on screen: theta (y down) decreases
    true_theta = theta - np.radians(angle_deg)
    result = search_free_block(moved, model, anchor=anchor, theta=theta, length=length,
                               width_per_length=ratio, step=2.0, max_rings=6, min_rings=2,
                               d_theta=np.radians(4.0), d_length=0.05, final_step=0.1)
    found_theta, found_length = result.extra
    assert np.hypot(*(result.point - true_anchor)) < 0.4
    assert abs(np.degrees(found_theta - true_theta)) < 1.0
    assert found_length == pytest.approx(scale * length, rel=0.02)


def test_anchored_block_recovers_a_rotated_tip(rng):
    image = textured_image(rng)
    anchor = np.array([100.0, 60.0])
    theta, length = np.radians(80.0), 40.0
    shape = BlockShape(rows=14, cols=6)
    model = BlockModel(shape, sample_block(image, anchor, theta, length, 14.0, shape),
                       anchor_share=1.0)
    # rotate the image 12 degrees about the anchor: the block swings, its anchor stays
    moved, matrix = warp_similarity(image, anchor, 12.0, 1.0, (0.0, 0.0))
    true_theta = theta - np.radians(12.0)
    true_tip = anchor + length * np.array([np.cos(true_theta), np.sin(true_theta)])
    start = anchor + length * np.array([np.cos(theta), np.sin(theta)])
    result = search_anchored_block(moved, model, anchor=anchor, tip=start, width=14.0, step=2.0,
                                   max_rings=8, min_rings=2, final_step=0.1)
    assert np.hypot(*(result.point - true_tip)) < 0.5


def test_block_model_matches_equations_3_to_5(rng):
    """The model's flattened fast path equals block_difference on both templates."""
    shape = BlockShape(rows=7, cols=5, centre_weight=3.0, margin_weight=1.0,
                       rgb_weights=(1.0, 0.5, 2.0))
    first = rng.uniform(0, 255, (7, 5, 3)).astype(np.float32)
    model = BlockModel(shape, first, anchor_share=0.25, zero_mean_share=0.4)
    model.adapt(rng.uniform(0, 255, (7, 5, 3)).astype(np.float32), 0.5)
    samples = rng.uniform(0, 255, (4, 7, 5, 3)).astype(np.float32)
    args = (model.weights, model.channel_weights, 0.4)
    expected = (0.25 * block_difference(first, samples, *args)
                + 0.75 * block_difference(model.adapted, samples, *args))
    np.testing.assert_allclose(model.difference(samples), expected, rtol=1e-4)


def test_keyframe_reset_moves_the_first_template_by_its_share(rng):
    """reset_adapted: the adapted template becomes the keyframe's sample, the first-frame
    template moves first_share of the way to it, and D follows both new templates."""
    shape = BlockShape(rows=6, cols=4, centre_weight=2.0, margin_weight=1.0)
    first = rng.uniform(0, 255, (6, 4, 3)).astype(np.float32)
    sample = rng.uniform(0, 255, (6, 4, 3)).astype(np.float32)
    model = BlockModel(shape, first, anchor_share=0.5)
    model.reset_adapted(sample, first_share=0.25)
    np.testing.assert_allclose(model.adapted, sample)
    np.testing.assert_allclose(model.first, 0.75 * first + 0.25 * sample, rtol=1e-6)
    kept = BlockModel(shape, first, anchor_share=0.5)
    kept.reset_adapted(sample)
    np.testing.assert_allclose(kept.first, first)
    model.reset_adapted(sample, first_share=1.0)
    assert model.difference(sample[None])[0] < 1e-4


def test_block_model_with_a_foreground_channel_matches_the_reference(rng):
    """4 channels (colours + p_fg): D of the colours (zero-mean share, both templates) plus the
    hinged background share of the middle line, against the formulas written out."""
    shape = BlockShape(rows=6, cols=5, centre_weight=2.0, margin_weight=1.0)
    first = rng.uniform(0, 255, (6, 5, 4)).astype(np.float32)
    first[..., 3] = rng.uniform(0, 1, (6, 5))
    model = BlockModel(shape, first, anchor_share=0.5, zero_mean_share=0.3,
                       foreground_weight=30.0)
    adapted = first.copy()
    adapted[..., :3] = rng.uniform(0, 255, (6, 5, 3))
    model.adapt(adapted, 0.3)
    samples = rng.uniform(0, 255, (9, 6, 5, 4)).astype(np.float64)
    samples[..., 3] = rng.uniform(0, 1, (9, 6, 5))
    args = (model.weights, model.channel_weights, 0.3)
    colours = samples[..., :3]
    expected = (0.5 * block_difference(first[..., :3], colours, *args)
                + 0.5 * block_difference(model.adapted[..., :3], colours, *args))
    middle = samples[:, :, 2, 3]   # the middle column of a 5-wide block
    expected += 30.0 * np.clip(1.0 - 2.0 * middle, 0.0, 1.0).mean(axis=1)
    np.testing.assert_allclose(model.difference(samples), expected, rtol=1e-4)
    # a larger batch after a smaller one (the tiled references grow) gives the same values
    np.testing.assert_allclose(model.difference(np.concatenate([samples, samples]))[:9],
                               model.difference(samples), rtol=1e-6)


def test_foreground_channel_penalises_blocks_on_background():
    shape = BlockShape(rows=4, cols=3)
    first = np.zeros((4, 3, 4), np.float32)
    model = BlockModel(shape, first, anchor_share=1.0, foreground_weight=40.0)
    on_body = np.zeros((1, 4, 3, 4), np.float32)
    on_body[..., 3] = 0.9
    off_body = on_body.copy()
    off_body[..., 1, 3] = 0.0   # the middle line lies on background colours
    assert model.difference(on_body)[0] == pytest.approx(0.0)
    assert model.difference(off_body)[0] == pytest.approx(40.0)


def test_rings_up_to_stacks_the_rings_in_order():
    stacked = rings_up_to(3)
    assert stacked.shape == (49, 2) and not stacked.flags.writeable
    np.testing.assert_array_equal(stacked, np.vstack([ring_offsets(r) for r in range(4)]))


@pytest.mark.parametrize("zero_mean_share", [0.0, 0.3])
def test_adapted_model_equals_a_model_built_from_its_templates(rng, zero_mean_share):
    """The tiled references refilled in place after adapting and after a keyframe reset give
    bit for bit the D of a model made afresh with the same two templates."""
    shape = BlockShape(rows=7, cols=4, centre_weight=2.0, margin_weight=1.0)
    first = rng.uniform(0, 255, (7, 4, 4)).astype(np.float32)
    first[..., 3] = rng.uniform(0, 1, (7, 4))
    options = dict(anchor_share=0.5, zero_mean_share=zero_mean_share, foreground_weight=30.0)
    model = BlockModel(shape, first, **options)
    samples = rng.uniform(0, 255, (12, 7, 4, 4)).astype(np.float32)
    samples[..., 3] = rng.uniform(0, 1, (12, 7, 4))
    model.difference(samples)          # the tiles now hold 12 candidates
    for step in range(3):
        model.adapt(samples[step], 0.2)
        fresh = BlockModel(shape, model.first, **options)
        fresh.reset_adapted(model.adapted)
        np.testing.assert_array_equal(model.difference(samples), fresh.difference(samples))
    model.reset_adapted(samples[5], first_share=0.5)
    fresh = BlockModel(shape, model.first, **options)
    fresh.reset_adapted(model.adapted)
    np.testing.assert_array_equal(model.difference(samples[:8]), fresh.difference(samples[:8]))
