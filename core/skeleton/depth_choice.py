"""Centre to fringe with the depth ambiguity decided over the whole clip (paper section 4).

A joint lies on its pixel's viewing ray at its bone's length from its (known) parent: the
intersection of a ray and a sphere, two points (the bone pointing towards or away from the
camera), or none when the ray misses the sphere (then the sphere's point closest to the ray).
The paper takes the joints one by one; here the two-way choices of a group of joints (a limb:
elbow and wrist; the pelvis with the hips; ...), with a third choice per joint, the bone lying
across the view a little shorter than its length (a bone seen at nearly its full length gives
two intersections that a pixel of noise or a per cent of length error throws tens of centimetres
towards or away from the camera), are decided together over all frames by dynamic
programming (Viterbi) on the state (choice at t-1, choice at t): the cost adds joint limits and
body shape per frame (weighted by the 2D track's confidence) and the joints' acceleration from
frame to frame, so the path through a crossing (the bone perpendicular to the ray, where both
choices meet) is the one that keeps moving the same way.
"""

import itertools

import numpy as np


# no joint of a body lies this close to the camera (m along its ray): an intersection nearer
# than that (a parent placed too near by a bad track) is not taken
MIN_RANGE_M = 0.2


def ray_sphere(rays, centres, length):
    """Points on unit rays from the camera centre at ``length`` from ``centres``.

    rays (F, 3) unit, centres (F, 3) metres, length float metres. Returns (F, 2, 3): the near and
    the far intersection, the near one replaced by the far where it lies nearer to the camera
    than MIN_RANGE_M; where the ray misses (or meets the sphere only behind the camera) both are
    the sphere's point closest to the ray.
    """
    # |lambda r - c|^2 = L^2  ->  lambda = r.c -+ sqrt((r.c)^2 - |c|^2 + L^2)
    along = np.einsum("fi,fi->f", rays, centres)
    disc = along ** 2 - np.einsum("fi,fi->f", centres, centres) + length ** 2
    root = np.sqrt(np.maximum(disc, 0.0))
    near = along - root
    far = along + root
    near = np.where(near > MIN_RANGE_M, near, far)
    out = np.stack([near[:, None] * rays, far[:, None] * rays], axis=1)
    # a miss: the point of the sphere nearest to the ray is c + L (p - c) / |p - c|, p = (r.c) r
    miss = (disc < 0.0) | (far <= 0.0)
    if miss.any():
        closest = np.maximum(along[miss], 0.0)[:, None] * rays[miss]
        offset = closest - centres[miss]
        norm = np.maximum(np.linalg.norm(offset, axis=1, keepdims=True), 1e-12)
        point = centres[miss] + length * offset / norm
        out[miss] = point[:, None, :]
    return out


def ray_foot(rays, centres):
    """The point of each unit ray (F, 3) nearest to its centre (F, 3), metres, and its distance
    from the centre: ((F, 3), (F,)). A point behind the camera is taken at the camera."""
    along = np.maximum(np.einsum("fi,fi->f", rays, centres), 0.0)
    points = along[:, None] * rays
    return points, np.linalg.norm(points - centres, axis=1)


def group_states(rays, anchors, chain, lengths, *, in_plane=False):
    """Positions of a group's joints under each combination of choices.

    rays: {joint: (F, 3) unit rays}; anchors: {joint: (F, 3)} known joints; chain: list of
    (joint, parent) with each parent an anchor or earlier in the chain; lengths: {joint: bone
    length m}. Each joint is near (0) or far (1) on its ray (ray_sphere) or, with ``in_plane``,
    also (2) the ray's point nearest its parent: the bone as seen, across the view, shorter
    than its length. Returns ((F, S, K, 3) positions m, (F, S) shortfall): S = 2**K states (3**K
    with ``in_plane``), digit k of a state (base 2 or 3, first joint most significant) joint k's
    choice; shortfall the sum over the group's in-plane joints of ((length - distance) /
    length)^2 (0 for near/far choices).
    """
    count = len(chain)
    frames = next(iter(rays.values())).shape[0]
    states = list(itertools.product((0, 1, 2) if in_plane else (0, 1), repeat=count))
    out = np.empty((frames, len(states), count, 3))
    shortfall = np.zeros((frames, len(states)))
    for s, choice in enumerate(states):
        known = dict(anchors)
        for k, (joint, parent) in enumerate(chain):
            if choice[k] == 2:
                known[joint], distance = ray_foot(rays[joint], known[parent])
                short = np.maximum(lengths[joint] - distance, 0.0) / lengths[joint]
                shortfall[:, s] += short ** 2
            else:
                known[joint] = ray_sphere(rays[joint], known[parent],
                                          lengths[joint])[:, choice[k]]
            out[:, s, k] = known[joint]
    return out, shortfall


def viterbi_second_order(positions, unary, *, accel_sigma_m, origin=None, step_cost=None,
                         robust=None):
    """The least-cost path of states over frames.

    positions (F, S, K, 3) m; unary (F, S) costs; origin (F, 3) or None: positions are taken
    relative to it (the group's anchor), so the body's travel does not count as acceleration;
    step_cost (F, S, S) or None: the cost of state a on frame t-1 followed by b on frame t at
    [t, a, b] (row 0 unused).
    Path cost: sum of unary + sum_t |X_t - 2 X_(t-1) + X_(t-2)|^2 / accel_sigma_m^2 over the
    group's joints, + the same for first differences at the first step, + the step costs.
    robust: None, or the scale k (in units of accel_sigma_m) of a Cauchy loss on each step's
    motion cost s: k^2 log(1 + s / k^2) in place of s (quadratic well under k scales, growing
    only logarithmically beyond).
    Returns ((F,) int states, float cost of that path).
    """
    frames, count = unary.shape
    rel = positions if origin is None else positions - origin[:, None, None, :]

    def motion(cost):
        # the Cauchy loss k^2 log(1 + s / k^2) of the motion costs s, or s itself
        return cost if robust is None else robust ** 2 * np.log1p(cost / robust ** 2)

    if frames == 1:
        return np.array([int(np.argmin(unary[0]))]), float(np.min(unary[0]))
    # pair state (a, b) = (state at t-1, state at t); cost[a, b] of the best path ending there
    step = rel[1][None, :] - rel[0][:, None]  # (S_prev, S, K, 3)
    cost = unary[0][:, None] + unary[1][None, :] + motion((step ** 2).sum(axis=(2, 3)) / (
        4.0 * accel_sigma_m ** 2))
    if step_cost is not None:
        cost = cost + step_cost[1]
    back = np.zeros((frames, count, count), dtype=np.int64)
    for t in range(2, frames):
        # acceleration for (c, a, b): X_t[b] - 2 X_(t-1)[a] + X_(t-2)[c]
        acc = (rel[t][None, None, :] - 2.0 * rel[t - 1][None, :, None]
               + rel[t - 2][:, None, None])
        # (c, a, b)
        total = cost[:, :, None] + motion((acc ** 2).sum(axis=(3, 4)) / accel_sigma_m ** 2)
        back[t] = np.argmin(total, axis=0)
        cost = np.min(total, axis=0) + unary[t][None, :]
        if step_cost is not None:
            cost = cost + step_cost[t]
    a, b = np.unravel_index(int(np.argmin(cost)), cost.shape)
    path = np.empty(frames, dtype=np.int64)
    path[-1], path[-2] = b, a
    for t in range(frames - 1, 1, -1):
        path[t - 2] = back[t][path[t - 1], path[t]]
    return path, float(cost[a, b])


def planted_step_cost(points, ray, anchor, *, still_m, sigma_m):
    """Step costs (F, S, S) for viterbi_second_order: a foot whose image stands still stays at
    its depth. points (F, S, 3) m, the joint under each state; ray (F, 3) its unit viewing ray;
    anchor (F, 3) m, a joint near it whose depth scales the ray's turn to metres. On frame t the
    image moves by about |ray_t - ray_(t-1)| |anchor_t| metres across the view; below
    ``still_m`` (weight 1 - move / still_m) the change of distance from the camera from state a
    to state b costs weight ((|X_t[b]| - |X_(t-1)[a]|) / sigma_m)^2; row 0 is zero."""
    frames, count = points.shape[:2]
    out = np.zeros((frames, count, count))
    if frames < 2:
        return out
    move = np.linalg.norm(np.diff(ray, axis=0), axis=1) * np.linalg.norm(anchor[1:], axis=1)
    weight = np.clip(1.0 - move / still_m, 0.0, 1.0)
    depth = np.linalg.norm(points, axis=2)
    change = depth[1:, None, :] - depth[:-1, :, None]  # (F-1, a, b)
    out[1:] = weight[:, None, None] * (change / sigma_m) ** 2
    return out


def greedy_path(positions, origin=None):
    """The paper's frame-by-frame choice: each frame the state nearest to the previous frame's
    choice (first frame: every joint on its near intersection). Returns (F,) int states."""
    rel = positions if origin is None else positions - origin[:, None, None, :]
    path = np.zeros(len(positions), dtype=np.int64)
    for t in range(1, len(positions)):
        distance = ((rel[t] - rel[t - 1][path[t - 1]]) ** 2).sum(axis=(1, 2))
        path[t] = int(np.argmin(distance))
    return path


def bend_sine(a, b, c, axis):
    """Signed sine of the bend at b of the chain a-b-c about ``axis`` (all (F, 3)): (F,)."""
    first, second = b - a, c - b
    cross = np.cross(first, second)
    norm = np.linalg.norm(first, axis=1) * np.linalg.norm(second, axis=1)
    return np.einsum("fi,fi->f", cross, axis) / np.maximum(norm, 1e-12)


def alignment_cost(vectors, reference):
    """1 - cos of the angle between (F, S, 3) vectors and (F, 3) reference directions: (F, S)."""
    dot = np.einsum("fsi,fi->fs", vectors, reference)
    norm = np.linalg.norm(vectors, axis=2) * np.linalg.norm(reference, axis=1)[:, None]
    return 1.0 - dot / np.maximum(norm, 1e-12)


def hinge_sine(first, second, across):
    """Signed sine of the angle between second segments (..., 3) and the hinge planes of the
    first (..., 3): the plane containing the first segment normal to the part of ``across``
    (..., 3; the hinge's nominal axis) perpendicular to it. (...,), 0 for a segment in the
    plane, positive towards ``across``."""
    unit = first / np.maximum(np.linalg.norm(first, axis=-1, keepdims=True), 1e-12)
    axis = across - np.einsum("...i,...i->...", across, unit)[..., None] * unit
    axis /= np.maximum(np.linalg.norm(axis, axis=-1, keepdims=True), 1e-12)
    return np.einsum("...i,...i->...", second, axis) / np.maximum(
        np.linalg.norm(second, axis=-1), 1e-12)
