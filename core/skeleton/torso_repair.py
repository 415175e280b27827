"""Repair of lost torso points in 2D tracks before the reconstruction (SolveOptions.torso_repair).

    torso_outliers(xy, confidence) -> (F, 16) bool, the torso points taken as lost
    repair_torso(xy, confidence) -> (F, 16, 2) px, those points predicted from their neighbours

The key triangle (shoulders, chest) is a three-point pose: one shoulder the tracker lost turns
the whole body (a shoulder drifted below the chest turns every P3P candidate upside down, so
no choice over the clip can be right; docs/history.md). A torso point is taken as lost
when it lies further from its torso neighbour than OUTLIER_RATIO times that distance's median
over the clip, when its track has no confidence (under UNKNOWN_CONFIDENCE: a track made
outside vidmocap or edited by hand that marks the point unknown), or when it is the less
confident shoulder of a triangle whose shoulders' midpoint
lies below the chest (against the pelvis-to-chest direction of the image). A lost point is
replaced by its position on the nearest frame where it was not lost, carried by the 2D
similarity (rotation, scale, shift) that best maps the torso points kept on both frames.
"""

import numpy as np

from ..body import JOINT_INDEX

# each torso joint and the neighbour whose distance tests it
TORSO_NEIGHBOUR = {"shoulder_l": "chest", "shoulder_r": "chest", "neck": "chest",
                   "pelvis": "chest", "hip_l": "pelvis", "hip_r": "pelvis", "chest": "neck"}
TORSO = [JOINT_INDEX[name] for name in TORSO_NEIGHBOUR]
# a torso point further from its neighbour than this many times the clip's median is lost
OUTLIER_RATIO = 2.5
# a torso point whose track has (next to) no confidence is unknown, hence lost
UNKNOWN_CONFIDENCE = 0.01
# a similarity needs at least this many points kept on both frames
MIN_SHARED_POINTS = 2


def torso_outliers(xy, confidence):
    """The torso points taken as lost (module docstring): (F, 16) bool, False off the torso.
    xy (F, 16, 2) px, confidence (F, 16) in [0, 1]."""
    lost = np.zeros(xy.shape[:2], dtype=bool)
    lost[:, TORSO] = confidence[:, TORSO] < UNKNOWN_CONFIDENCE
    for name, neighbour in TORSO_NEIGHBOUR.items():
        distance = np.linalg.norm(xy[:, JOINT_INDEX[name]] - xy[:, JOINT_INDEX[neighbour]], axis=1)
        lost[:, JOINT_INDEX[name]] |= distance > OUTLIER_RATIO * np.median(distance)
    chest, pelvis = xy[:, JOINT_INDEX["chest"]], xy[:, JOINT_INDEX["pelvis"]]
    left, right = JOINT_INDEX["shoulder_l"], JOINT_INDEX["shoulder_r"]
    rise = 0.5 * (xy[:, left] + xy[:, right]) - chest
    inverted = np.einsum("fi,fi->f", rise, chest - pelvis) < 0
    # the less confident shoulder of an inverted triangle (both when equally confident)
    lost[:, left] |= inverted & (confidence[:, left] <= confidence[:, right])
    lost[:, right] |= inverted & (confidence[:, right] <= confidence[:, left])
    return lost


def fit_similarity(source, target):
    """The 2D similarity (rotation, scale, shift) mapping points source (N, 2) onto target
    (N, 2) in least squares: a function of points (M, 2) px -> (M, 2) px."""
    source_mean, target_mean = source.mean(axis=0), target.mean(axis=0)
    a = (source - source_mean) @ np.array([1.0, 1j])
    b = (target - target_mean) @ np.array([1.0, 1j])
    # complex least squares: b = s a with s = scale * exp(i angle)
    s = np.vdot(a, b) / max(float(np.vdot(a, a).real), 1e-12)

    def apply(points):
        z = s * ((points - source_mean) @ np.array([1.0, 1j]))
        return np.stack([z.real, z.imag], axis=-1) + target_mean
    return apply


def repair_torso(xy, confidence):
    """Tracks xy (F, 16, 2) px with the lost torso points (torso_outliers) replaced: each by
    its position on the nearest frame where it was kept, carried by fit_similarity of the
    torso points kept on both frames (left as it is without MIN_SHARED_POINTS of them, or
    when it is lost on every frame). Returns a new (F, 16, 2) array, px."""
    lost = torso_outliers(xy, confidence)
    repaired = xy.copy()
    for joint in TORSO:
        kept = np.flatnonzero(~lost[:, joint])
        if len(kept) == 0:
            continue
        for t in np.flatnonzero(lost[:, joint]):
            source = kept[np.argmin(np.abs(kept - t))]
            shared = [k for k in TORSO if k != joint and not lost[source, k] and not lost[t, k]]
            if len(shared) < MIN_SHARED_POINTS:
                continue
            carry = fit_similarity(xy[source, shared], xy[t, shared])
            repaired[t, joint] = carry(xy[source, joint][None])[0]
    return repaired
