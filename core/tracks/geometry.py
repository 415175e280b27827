"""Geometry and gap filling of the 2D tracker (``core.tracks.tracker``): the trunk's own frame, crop
boxes, the body's image scale from the marked frame, and section 3.2's interpolation of
unreliable runs."""

import numpy as np

from ..body import JOINT_INDEX
from .plan import anatomical_length


def unit(theta):
    return np.array([np.cos(theta), np.sin(theta)])


def trunk_frame(neck, pelvis):
    """Origin, axis u (neck -> pelvis), normal v and length of the trunk segment."""
    axis = pelvis - neck
    length = max(float(np.hypot(*axis)), 1e-6)
    u = axis / length
    return neck, u, np.array([-u[1], u[0]]), length


def to_trunk(point, frame):
    origin, u, v, length = frame
    d = point - origin
    return np.array([d @ u, d @ v]) / length


def from_trunk(local, frame):
    origin, u, v, length = frame
    return origin + length * (local[0] * u + local[1] * v)


def crop_box(work, offset):
    """(x0, y0, x1, y1) frame pixels of a working crop (h, w, C) whose corner is at offset."""
    h, w = work.shape[:2]
    return offset[0], offset[1], offset[0] + w, offset[1] + h


def pixels_per_height(xy):
    """Image pixels per unit of body height, from the marked frame's bone lengths.

    Foreshortening only shortens a bone, so the upper quartile of the per-bone ratios is used.
    """
    pairs = [("head_top", "neck"), ("neck", "pelvis"), ("shoulder_l", "elbow_l"),
             ("elbow_l", "wrist_l"), ("shoulder_r", "elbow_r"), ("elbow_r", "wrist_r"),
             ("hip_l", "knee_l"), ("knee_l", "ankle_l"), ("hip_r", "knee_r"),
             ("knee_r", "ankle_r")]
    ratios = [np.hypot(*(xy[JOINT_INDEX[b]] - xy[JOINT_INDEX[a]])) / anatomical_length(a, b)
              for a, b in pairs]
    return float(np.percentile(ratios, 75))


def interpolate_unreliable(xy, confidence, keyed, reliable_ratio, max_gap):
    """Section 3.2: runs of at most ``max_gap`` unreliable frames between two reliable ones are
    replaced by the linear interpolation of the reliable neighbours.

    xy: (F, J, 2); confidence: (F, J); keyed: (F, J) bool (always reliable). Returns a new xy.
    """
    out = xy.copy()
    reliable = (confidence >= reliable_ratio) | keyed
    n = len(xy)
    for j in range(xy.shape[1]):
        f = 0
        while f < n:
            if reliable[f, j]:
                f += 1
                continue
            start = f
            while f < n and not reliable[f, j]:
                f += 1
            before, after = start - 1, f
            if before < 0 or after >= n or after - start > max_gap:
                continue
            t = (np.arange(start, after) - before) / (after - before)
            out[start:after, j] = ((1 - t)[:, None] * xy[before, j]
                                   + t[:, None] * xy[after, j])
    return out
