"""Several anchored block searches stepped together (beyond the paper; speed only).

Once the trunk is found, the four limbs are independent chains: the left and the right
shoulder (and hip, elbow, knee, wrist, ankle) are searched from joints already known, with
costs that do not depend on each other. ``search_anchored_blocks`` walks their search paths
(``search_path.ring_walk``) in lock-step and evaluates each round's candidates of all of them
together: one ``block_grids``, one ``cv2.remap`` and one ``sibling_difference`` per block
shape instead of one each per search. Each search finds what it finds on its own
(``search_anchored_block``, the one-search form): the same path, the same candidates and costs.
"""

from dataclasses import dataclass

import numpy as np

from .morph_block import block_grids, sample_blocks, sibling_difference
from .search_path import ring_walk


@dataclass
class AnchoredSearch:
    """The arguments of one anchored block search (``search_anchored_block``).

    model: BlockModel; anchor, tip: (2,) pixels of the working image; width: block width n in
    pixels, or None with width_per_length (n = width_per_length x m); walk: the keyword
    arguments of ``ring_walk`` (step, max_rings, min_rings, final_step, refine_rings);
    extra_cost(tips (K, 2), thetas (K,), lengths (K,)) -> (K,) or None.
    """
    model: object
    anchor: np.ndarray
    tip: np.ndarray
    width: object
    width_per_length: object
    walk: dict
    extra_cost: object = None


def search_anchored_block(image, model, *, anchor, tip, width, step, max_rings, min_rings=1,
                          final_step=0.25, refine_rings=2, width_per_length=None,
                          extra_cost=None):
    """Find the tip of a block whose anchor is fixed at its tracked parent joint (section 3.2).

    The search path (figure 4, ``search_path.ring_walk``) runs over the tip (the child joint);
    each tip point fixes theta and m of the block from ``anchor``. Width n = ``width`` px, or
    width_per_length * m when given. extra_cost(tips (K, 2), thetas (K,), lengths (K,)) -> (K,)
    is added to D. Returns SearchResult with point = tip and extra = (theta, length).
    """
    walk = dict(step=step, max_rings=max_rings, min_rings=min_rings, final_step=final_step,
                refine_rings=refine_rings)
    search = AnchoredSearch(model, anchor=np.asarray(anchor, np.float64).reshape(2), tip=tip,
                            width=width, width_per_length=width_per_length, walk=walk,
                            extra_cost=extra_cost)
    return search_anchored_blocks(image, [search])[0]


def search_anchored_blocks(image, searches):
    """Run independent AnchoredSearch-es on image (H, W, C) float32 in lock-step; returns one
    SearchResult per search (point = tip, extra = (theta, length)), in order."""
    walks = [ring_walk(np.asarray(s.tip, np.float64), independent=True, **s.walk)
             for s in searches]
    requests = [next(walk) for walk in walks]
    results = [None] * len(searches)
    active = list(range(len(searches)))
    while active:
        groups = {}
        for i in active:
            groups.setdefault(searches[i].model.sibling_key(), []).append(i)
        answers = {}
        for members in groups.values():
            answers.update(zip(members, _costs(image, [searches[i] for i in members],
                                               [requests[i][0] for i in members])))
        still = []
        for i in active:
            try:
                requests[i] = walks[i].send(answers[i])
                still.append(i)
            except StopIteration as stop:
                results[i] = stop.value
        active = still
    return results


def _costs(image, searches, point_sets):
    """(costs (K_i,), extras (K_i, 2) = theta, length) for each search's candidate tips
    point_sets[i] (K_i, 2); the searches' models share one sibling_key."""
    counts = [len(points) for points in point_sets]
    points = np.concatenate(point_sets)
    anchors = np.repeat(np.array([s.anchor for s in searches], np.float64), counts, axis=0)
    # theta and m of each block from its anchor to the candidate tip
    extras = np.empty((len(points), 2))
    delta = points - anchors
    thetas = np.arctan2(delta[:, 1], delta[:, 0], out=extras[:, 0])
    lengths = np.maximum(np.hypot(delta[:, 0], delta[:, 1]), 1e-3, out=extras[:, 1])
    own = np.cumsum([0] + counts)
    widths = np.concatenate([
        np.full(n, s.width, np.float64) if s.width_per_length is None
        else s.width_per_length * lengths[a:b]
        for s, n, a, b in zip(searches, counts, own[:-1], own[1:])])
    shape = searches[0].model.shape
    map_x, map_y = block_grids(anchors, thetas, lengths, widths, shape)
    cost = sibling_difference([s.model for s in searches],
                              sample_blocks(image, map_x, map_y, shape.rows), counts)
    answers = []
    for s, a, b in zip(searches, own[:-1], own[1:]):
        part = cost[a:b]
        if s.extra_cost is not None:
            part = part + s.extra_cost(point_sets[len(answers)], thetas[a:b], lengths[a:b])
        answers.append((part, extras[a:b]))
    return answers
