"""Lock-step anchored searches (core.tracks.sibling_search) against the searches one by one."""

import cv2
import numpy as np
import pytest

from core.tracks.morph_block import BlockModel, BlockShape, sample_block, sibling_difference
from core.tracks.sibling_search import AnchoredSearch, search_anchored_block, search_anchored_blocks


def four_channel_texture(rng, size=(220, 260)):
    """Smooth random colours 0..255 and a smooth 4th channel 0..1, float32 (H, W, 4)."""
    noise = rng.uniform(0, 1, size=(size[0] // 5, size[1] // 5, 4)).astype(np.float32)
    noise[..., :3] *= 255.0
    image = cv2.resize(noise, (size[1], size[0]), interpolation=cv2.INTER_CUBIC)
    return cv2.GaussianBlur(image, (0, 0), 1.5)


def limb_searches(rng, image):
    """Four searches as a frame's limbs: two block shapes, two sides each, different anchors,
    steps, widths (one growing with its length) and priors."""
    options = dict(anchor_share=0.5, zero_mean_share=0.3, foreground_weight=30.0)
    searches = []
    for k, (rows, cols, width, per_length) in enumerate(
            [(12, 5, 12.0, None), (12, 5, 11.0, None), (9, 4, None, 0.3), (9, 4, None, 0.3)]):
        anchor = rng.uniform(70, 150, 2)
        theta = rng.uniform(0, 2 * np.pi)
        length = rng.uniform(30, 45)
        shape = BlockShape(rows=rows, cols=cols, extension=0.2)
        first = sample_block(image, anchor, theta, length, width or per_length * length, shape)
        model = BlockModel(shape, first, **options)
        model.adapt(sample_block(image, anchor + 1.0, theta, length, width or 12.0, shape), 0.1)
        tip = anchor + (length + 4.0) * np.array([np.cos(theta + 0.2), np.sin(theta + 0.2)])
        pred = tip + rng.normal(0, 2, 2)

        def prior(points, thetas, lengths, pred=pred, k=k):
            return (0.01 * (k + 1)) * np.einsum("ij,ij->i", points - pred, points - pred)
        walk = dict(step=2.0 + 0.5 * k * k, max_rings=6, min_rings=2, final_step=0.25,
                    refine_rings=1)
        searches.append(AnchoredSearch(model, anchor=anchor, tip=tip, width=width,
                                       width_per_length=per_length, walk=walk,
                                       extra_cost=prior))
    return searches


def test_lock_step_searches_find_what_each_search_finds_alone(rng):
    """Four searches of two block shapes together against each one on its own."""
    image = four_channel_texture(rng)
    searches = limb_searches(rng, image)
    together = search_anchored_blocks(image, searches)
    for s, found in zip(searches, together):
        alone = search_anchored_block(image, s.model, anchor=s.anchor, tip=s.tip, width=s.width,
                                      width_per_length=s.width_per_length,
                                      extra_cost=s.extra_cost, **s.walk)
        np.testing.assert_array_equal(found.point, alone.point)
        np.testing.assert_array_equal(found.extra, alone.extra)
        assert found.cost == alone.cost
        assert (found.evaluated, found.rings) == (alone.evaluated, alone.rings)


def test_no_searches_give_no_results():
    assert search_anchored_blocks(np.zeros((8, 8, 4), np.float32), []) == []


def test_sibling_difference_compares_each_share_with_its_own_model(rng):
    shape = BlockShape(rows=6, cols=4)
    options = dict(anchor_share=0.5, zero_mean_share=0.3, foreground_weight=30.0)
    left = BlockModel(shape, rng.uniform(0, 255, (6, 4, 4)).astype(np.float32), **options)
    right = BlockModel(shape, rng.uniform(0, 255, (6, 4, 4)).astype(np.float32), **options)
    assert left.sibling_key() == right.sibling_key()
    samples = rng.uniform(0, 255, (7, 6, 4, 4)).astype(np.float32)
    both = sibling_difference([left, right], samples, [3, 4])
    np.testing.assert_allclose(both[:3], left.difference(samples[:3]), rtol=1e-6)
    np.testing.assert_allclose(both[3:], right.difference(samples[3:]), rtol=1e-6)
    assert both[0] == pytest.approx(left.difference(samples[:1])[0], rel=1e-6)
