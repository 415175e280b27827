"""The search path of figure 4 (section 3.1), shared by the block searches (``morph_block``,
``sibling_search``).

Square rings of growing radius are visited around a predicted point; the walk stops when a
whole ring brings no better cost; it then repeats at half the step around the best point down
to a sub-pixel step. ``ring_walk`` is the path as a generator (it asks for the costs of each
ring's points), so several independent searches can be stepped together; ``ring_search``
drives one walk with a cost function.
"""

import functools
from dataclasses import dataclass

import numpy as np


@functools.lru_cache(maxsize=128)
def ring_offsets(radius):
    """Integer offsets (N, 2) on the square ring at Chebyshev distance ``radius`` (figure 4).

    Ring 0 is the centre; ring r holds 8 r points, in spiral (clockwise from the top-left) order.
    The array is cached and read-only.
    """
    if radius == 0:
        out = np.zeros((1, 2))
        out.flags.writeable = False
        return out
    r = radius
    top = [(dx, -r) for dx in range(-r, r)]
    right = [(r, dy) for dy in range(-r, r)]
    bottom = [(dx, r) for dx in range(r, -r, -1)]
    left = [(-r, dy) for dy in range(r, -r, -1)]
    out = np.array(top + right + bottom + left, dtype=np.float64)
    out.flags.writeable = False
    return out


@functools.lru_cache(maxsize=32)
def rings_up_to(radius):
    """Offsets (N, 2) of rings 0..radius stacked in order (``ring_offsets``), N = (2 r + 1)^2.
    Cached and read-only."""
    out = np.vstack([ring_offsets(r) for r in range(radius + 1)])
    out.flags.writeable = False
    return out


@dataclass
class SearchResult:
    """Best point (2,), its cost (lower is better), the extra values cost_fn returned for it,
    the number of candidates evaluated and the rings walked at the coarsest step."""
    point: np.ndarray
    cost: float
    extra: object
    evaluated: int
    rings: int


def ring_search(cost_fn, centre, **walk):
    """Search path of figure 4 with the paper's stopping rule, then coarse-to-fine refinement.

    cost_fn(points (K, 2), level) -> (costs (K,), extras (K, ...) array or None); lower cost is
    better (cost = 1 / S); ``level`` is 0 on the coarse walk and n on the n-th halving of the
    step. ``walk``: the keyword arguments of ``ring_walk``, which describes the path. Returns
    a SearchResult.
    """
    path = ring_walk(centre, **walk)
    try:
        request = next(path)
        while True:
            request = path.send(cost_fn(*request))
    except StopIteration as stop:
        return stop.value


def ring_walk(centre, *, step, max_rings, min_rings=1, final_step=0.25, refine_rings=2,
              independent=False):
    """The search path of ``ring_search`` as a generator: it yields (points (K, 2), level) and
    is sent back (costs (K,), extras) for them; its return value is the SearchResult (several
    walks can so be stepped together, ``sibling_search``).

    Rings of growing radius (``step`` pixels apart) are visited around ``centre``; after
    ring ``min_rings`` the walk stops as soon as one whole ring brings no better cost, or at
    ``max_rings``. The search then repeats around the best point with the step halved (at most
    ``refine_rings`` rings, same stopping rule) until the step is below ``final_step``.
    independent: the costs do not depend on earlier requests; ring min_rings + 1, which the
    walk always visits, is then requested together with rings 0..min_rings (fewer requests,
    the same result).
    """
    centre = np.asarray(centre, np.float64).reshape(2)
    min_rings = min(min_rings, max_rings)
    batched = min(min_rings + 1, max_rings) if independent else min_rings
    first = rings_up_to(batched)
    costs, extras = yield centre + first * step, 0
    inner = (2 * min_rings + 1) ** 2  # rings 0..min_rings: the first (2 r + 1)^2 points
    k = int(costs[:inner].argmin())
    best_point, best_cost = centre + first[k] * step, float(costs[k])
    best_extra = None if extras is None else extras[k]
    evaluated = len(first)
    rings = min_rings
    walk_on = True
    if batched > min_rings:
        rings = batched
        k = inner + int(costs[inner:].argmin())
        walk_on = costs[k] < best_cost  # else a whole ring without a better similarity
        if walk_on:
            best_point, best_cost = centre + first[k] * step, float(costs[k])
            best_extra = None if extras is None else extras[k]
    for r in range(batched + 1, max_rings + 1 if walk_on else 0):
        offsets = ring_offsets(r)
        costs, extras = yield centre + offsets * step, 0
        evaluated += len(offsets)
        rings = r
        k = int(costs.argmin())
        if costs[k] >= best_cost:
            break  # a whole ring without a better similarity: stop (section 3.1)
        best_point, best_cost = centre + offsets[k] * step, float(costs[k])
        best_extra = None if extras is None else extras[k]
    level_step, level = step / 2.0, 1
    while level_step >= final_step:
        around = best_point.copy()
        for r in range(1, refine_rings + 1):
            offsets = ring_offsets(r)
            costs, extras = yield around + offsets * level_step, level
            evaluated += len(offsets)
            k = int(costs.argmin())
            if costs[k] >= best_cost:
                break
            best_point, best_cost = around + offsets[k] * level_step, float(costs[k])
            best_extra = None if extras is None else extras[k]
        level_step, level = level_step / 2.0, level + 1
    return SearchResult(point=best_point, cost=best_cost, extra=best_extra, evaluated=evaluated,
                        rings=rings)
