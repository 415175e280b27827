"""Keeping limbs apart: costs that stop a limb block locking onto another limb of the same colour.

Beyond the paper. The tracker places one block per part per frame; when two limbs of the same
colour (two legs in the same jeans, two sleeves) cross or touch, a block can slide onto the other
limb, or fold back onto its own parent block, match it as well as its own and never come back.
Two geometric costs, added to a candidate's D like the tracker's other priors:

- fold: the angle at a middle joint between a block and its parent block (knee: shin against
  thigh) below a limit (``track_plan.Part.min_fold_deg``) is penalised, hinged on the cosine;
- exclusion: a limb block lying on the blocks of the opposite limb (left against right leg,
  left against right arm) is penalised by the share of its middle line that does.

Points are image pixels, (K, 2) float64 for K candidates.
"""

import numpy as np

from .skeleton import JOINT_INDEX

# the opposite limb of each limb tip: its (anchor, tip) joint pairs
_LIMBS = {"l": {"leg": (("hip_l", "knee_l"), ("knee_l", "ankle_l")),
                "arm": (("shoulder_l", "elbow_l"), ("elbow_l", "wrist_l"))},
          "r": {"leg": (("hip_r", "knee_r"), ("knee_r", "ankle_r")),
                "arm": (("shoulder_r", "elbow_r"), ("elbow_r", "wrist_r"))}}
OPPOSITE_BLOCKS = {
    JOINT_INDEX[tip]: tuple((JOINT_INDEX[a], JOINT_INDEX[b])
                            for a, b in _LIMBS["r" if side == "l" else "l"][limb])
    for side, limbs in _LIMBS.items() for limb, pairs in limbs.items() for _a, tip in pairs}
# where along a candidate's middle line (fractions of its length) the overlap is measured; the
# anchor end is left out (both thighs start at the pelvis, side by side)
_ALONG = np.array([0.5, 0.75, 1.0])


def fold_hinge(points, anchor, parent, cos_limit):
    """(K,) in 0..1: how far the angle at ``anchor`` (2,) between the blocks to ``points``
    (K, 2) and to ``parent`` (2,) lies below the limit whose cosine is ``cos_limit`` (0 at or
    above the limit, 1 when folded flat onto the parent), measured on the cosine."""
    u = parent - anchor
    v = points - anchor
    cos = (v @ u) / np.maximum(np.hypot(v[:, 0], v[:, 1]) * np.hypot(*u), 1e-6)
    return np.maximum(cos - cos_limit, 0.0) / (1.0 - cos_limit)


def _point_segment_distance(points, a, b):
    """Distances (P, S) of points (P, 2) to segments a (S, 2) -> b (S, 2)."""
    ab = b - a
    ap = points[:, None, :] - a[None]
    t = np.clip(np.sum(ap * ab[None], axis=2) / np.maximum(np.sum(ab * ab, axis=1), 1e-9),
                0.0, 1.0)
    d = ap - t[:, :, None] * ab[None]
    return np.hypot(d[:, :, 0], d[:, :, 1])


def exclusion_overlap(anchor, points, width, segments, widths):
    """(K,) in 0..1: how much the blocks from ``anchor`` (2,) to ``points`` (K, 2), ``width`` px
    wide, lie on the other blocks ``segments`` (S, 2, 2) (ends, pixels), ``widths`` (S,) px.

    At each of three points of a candidate's middle line (half-way, three quarters, the tip)
    the overlap is 1 - d / (mean width of the two blocks), clipped to 0..1, d the distance to
    the nearest other block's middle line (0 for blocks side by side, 1 on top of each other);
    the result is the mean over the three points.
    """
    k = len(points)
    if k == 0 or len(segments) == 0:
        return np.zeros(k)
    samples = anchor[None, None] + _ALONG[None, :, None] * (points - anchor)[:, None, :]
    d = _point_segment_distance(samples.reshape(-1, 2), segments[:, 0], segments[:, 1])
    share = np.clip(1.0 - d / (0.5 * (width + widths[None])), 0.0, 1.0).max(axis=1)
    return share.reshape(k, len(_ALONG)).mean(axis=1)
