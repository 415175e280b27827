"""The landmark model's 3D as a depth-order cue for the solve (near or far, bone by bone).

The geometry (bone lengths, the 2D, the camera) leaves each bone two depths: towards or away
from the camera. The model's world landmarks (tracks.json's "model_3d", core.io.formats.Tracks.
model_xyz) were learned from people and know which way a bone points. They are hips-centred
and scaled in metres but seen by a weak-perspective camera looking along their z, which is the
ray to the body, not the solved camera's optical axis; so a bone's cue is its relative depth
along that ray,

    c = m_z / |m|,   m = X_joint - X_parent in the model's frame,          (cue, in [-1, 1])

compared with the solve's d . r / |d| (d the solved bone, r the unit ray to the chest). A
rotation about the ray does not change either.

On tracked 2D the refinement also takes the model's depth of each joint behind the pelvis, in
metres once the model's body is scaled to the solve's (``joint_depths``): where the geometry
leaves a joint's depth loose, the two estimates err about alike and independently.

A faceless figure is sometimes read from behind: the model then returns the body reflected in
depth (c -> -c for every bone), with or without its sides swapped. Which reading a frame holds
is decided by the torso the geometry already solved (``frame_reflection``).
"""

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import gaussian_filter1d

from ..body import BONES, JOINT_INDEX, JOINTS, bone_lengths_over_frames

# the bone ending in each joint (the pelvis: the spine, from the chest), as (joint, parent)
CUE_BONES = tuple((tail, head) if tail != "chest" else ("pelvis", "chest")
                  for _name, head, tail in BONES)
CUE_CHILD = np.array([JOINT_INDEX[j] for j, _p in CUE_BONES])
CUE_PARENT = np.array([JOINT_INDEX[p] for _j, p in CUE_BONES])
# a bone shorter than this in the model's 3D (m) gives no direction
MIN_MODEL_BONE_M = 0.02
# the cue's smoothing over time (seconds; 1.5 frames at 30 fps): the model runs frame by frame
# and its depths jitter; a symmetric Gaussian adds no delay
CUE_SMOOTH_S = 0.05


@dataclass
class ModelCue:
    """The model's depth cue of a clip: depth (F, 16) relative_depths, torso (F, 2) torso_cue,
    weight (F,) cue_weights."""
    depth: np.ndarray
    torso: np.ndarray
    weight: np.ndarray


def cue_from_tracks(tracks):
    """The ModelCue of core.io.formats.Tracks carrying model_xyz, else None: its depths smoothed
    over CUE_SMOOTH_S at the clip's frame rate (smooth_over_frames)."""
    model_xyz = getattr(tracks, "model_xyz", None)
    if model_xyz is None:
        return None
    return ModelCue(depth=smoothed_depths(tracks, CUE_SMOOTH_S),
                    torso=smooth_over_frames(torso_cue(model_xyz),
                                             CUE_SMOOTH_S * float(tracks.fps)),
                    weight=cue_weights(getattr(tracks, "model_presence", None), len(model_xyz)))


def smoothed_depths(tracks, smooth_s):
    """The relative_depths (F, 16) of the model's 3D of core.io.formats.Tracks (carrying
    model_xyz), smoothed over ``smooth_s`` seconds at the clip's frame rate."""
    return smooth_over_frames(relative_depths(tracks.model_xyz), smooth_s * float(tracks.fps))


def smooth_over_frames(values, sigma_frames):
    """Values (F, K) smoothed over frames by a Gaussian of ``sigma_frames``, NaNs left out of
    the mean (a frame whose neighbours are all NaN stays NaN): (F, K)."""
    if sigma_frames <= 0 or len(values) < 2:
        return values
    known = np.isfinite(values)
    total = gaussian_filter1d(np.where(known, values, 0.0), sigma_frames, axis=0, mode="nearest")
    weight = gaussian_filter1d(known.astype(np.float64), sigma_frames, axis=0, mode="nearest")
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(known | (weight > 0.05), total / weight, np.nan)


def relative_depths(model_xyz):
    """The model's relative depth of the bone ending in each joint: (F, 16) in [-1, 1], NaN for
    the chest (the key triangle's root) and where the model's 3D is absent or degenerate.
    model_xyz: (F, 16, 3) metres, the model's frame (z away from the camera)."""
    xyz = np.asarray(model_xyz, dtype=np.float64)
    out = np.full(xyz.shape[:2], np.nan)
    bone = xyz[:, CUE_CHILD] - xyz[:, CUE_PARENT]
    norm = np.linalg.norm(bone, axis=2)
    with np.errstate(invalid="ignore", divide="ignore"):
        value = np.where(norm > MIN_MODEL_BONE_M, bone[..., 2] / norm, np.nan)
    out[:, CUE_CHILD] = value
    return out


def solved_depths(bone, ray):
    """Relative depth along ``ray`` (F, 3 unit) of bones (F, ..., 3) m: d . r / |d|, (F, ...)."""
    r = ray.reshape(ray.shape[:1] + (1,) * (bone.ndim - 2) + (3,))
    return (bone * r).sum(axis=-1) / np.maximum(np.linalg.norm(bone, axis=-1), 1e-12)


def torso_directions(shoulder_l, shoulder_r, below):
    """The torso's facing and shoulder line from joints (F, 3) (``below``: a point on the body's
    axis under the shoulders, the chest or the pelvis): (F, 2, 3) unit vectors, rows the normal
    left x up (left: shoulder_r to shoulder_l, up: ``below`` to the shoulders' midpoint, made
    perpendicular to left) and the shoulder line."""
    left = shoulder_l - shoulder_r
    left = left / np.maximum(np.linalg.norm(left, axis=-1, keepdims=True), 1e-12)
    up = 0.5 * (shoulder_l + shoulder_r) - below
    up = up - (up * left).sum(axis=-1, keepdims=True) * left
    up = up / np.maximum(np.linalg.norm(up, axis=-1, keepdims=True), 1e-12)
    return np.stack([np.cross(left, up), left], axis=-2)


def torso_cue(model_xyz):
    """The model's torso depth cue: (F, 2) relative depths (z) of its facing and its shoulder line
    (torso_directions with the pelvis below), NaN where absent."""
    xyz = np.asarray(model_xyz, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        directions = torso_directions(xyz[:, JOINT_INDEX["shoulder_l"]],
                                      xyz[:, JOINT_INDEX["shoulder_r"]],
                                      xyz[:, JOINT_INDEX["pelvis"]])
    return directions[..., 2]


def torso_cue_cost(keys, torso, *, sigma):
    """The torso cue's cost (F, S) of candidate key triangles keys (F, S, 3, 3) m (rows
    shoulder_l, shoulder_r, chest): the Cauchy cost log(1 + ((g - c) / sigma)^2) of each
    candidate's facing and shoulder line relative depths g along the ray to its chest against
    the cue c (torso (F, 2), torso_cue; NaN: no cost)."""
    ray = keys[..., 2, :] / np.linalg.norm(keys[..., 2, :], axis=-1, keepdims=True)
    directions = torso_directions(keys[..., 0, :], keys[..., 1, :], keys[..., 2, :])
    g = np.einsum("fsdi,fsi->fsd", directions, ray)
    term = np.log1p(((g - np.nan_to_num(torso)[:, None]) / sigma) ** 2)
    return np.where(np.isfinite(torso)[:, None], term, 0.0).sum(axis=2)


def frame_reflection(torso, key, *, min_evidence=0.15):
    """Per frame, +1 when the model's 3D reads the body as the solved torso does, -1 when it reads
    it reflected in depth: the sign of the sum over the torso's facing and shoulder line of the
    solved relative depth times the cue's. torso (F, 2) torso_cue; key (F, 3, 3) m, the solved
    shoulder_l, shoulder_r, chest. A frame whose evidence |sum| is under ``min_evidence`` takes
    the nearest decided frame's sign (+1 when no frame is decided). Returns (F,) float64 of +-1."""
    ray = key[:, 2] / np.linalg.norm(key[:, 2], axis=1, keepdims=True)
    solved = np.einsum("fdi,fi->fd", torso_directions(key[:, 0], key[:, 1], key[:, 2]), ray)
    evidence = np.where(np.isfinite(torso), solved * np.nan_to_num(torso), 0.0).sum(axis=1)
    decided = np.flatnonzero(np.abs(evidence) >= min_evidence)
    if decided.size == 0:
        return np.ones(len(key))
    nearest = decided[np.abs(np.arange(len(key))[:, None] - decided[None, :]).argmin(axis=1)]
    return np.where(evidence[nearest] < 0, -1.0, 1.0)


def cue_weights(presence, frames):
    """Per-frame weight of the cue (F,): the model's pose presence, 1 where not given, 0 where
    NaN."""
    if presence is None:
        return np.ones(frames)
    p = np.asarray(presence, dtype=np.float64)
    return np.where(np.isfinite(p), np.clip(p, 0.0, 1.0), 0.0)


def group_cue_cost(states, chain, anchors, cue, ray, *, sigma):
    """The cue's per-frame cost (F, S) of a group's states (F, S, K, 3) m (core.skeleton.depth_choice.
    group_states; chain [(joint, parent), ...], anchors {joint: (F, 3)} the known parents): over
    the group's bones with a cue, the Cauchy cost log(1 + ((g - c) / sigma)^2) of the solved
    relative depth g along ``ray`` (F, 3 unit) against the cue c (cue (F, 16), relative_depths
    after frame_reflection; NaN: no cost). A cue the model got wrong costs a bounded amount."""
    cost = np.zeros(states.shape[:2])
    position = {joint: k for k, (joint, _parent) in enumerate(chain)}
    for k, (joint, parent) in enumerate(chain):
        c = cue[:, JOINT_INDEX[joint]]
        start = (states[:, :, position[parent]] if parent in position
                 else anchors[parent][:, None, :])
        g = solved_depths(states[:, :, k] - start, ray)
        term = np.log1p(((g - np.nan_to_num(c)[:, None]) / sigma) ** 2)
        cost += np.where(np.isfinite(c)[:, None], term, 0.0)
    return cost


def model_body_size_m(model_xyz):
    """The model's body size: the median over frames of its 15 bones' summed length, m (NaN
    where no frame has them all). model_xyz (F, 16, 3) m."""
    total = bone_lengths_over_frames(model_xyz).sum(axis=1)
    total = total[np.isfinite(total)]
    return float(np.median(total)) if total.size else float("nan")


def joint_depths(tracks, smooth_s, body_size_m):
    """The model's depth of each joint behind the pelvis along its z, scaled from the model's
    body to one of ``body_size_m`` (the summed length of the 15 bones, m) and smoothed over
    ``smooth_s`` seconds at the clip's frame rate: (F, 16) m, 0 at the pelvis, NaN where the
    model's 3D is absent. tracks: core.io.formats.Tracks carrying model_xyz."""
    xyz = np.asarray(tracks.model_xyz, dtype=np.float64)
    behind = xyz[..., 2] - xyz[:, JOINT_INDEX["pelvis"], None, 2]
    scale = body_size_m / model_body_size_m(xyz)
    return smooth_over_frames(behind * scale, smooth_s * float(tracks.fps))
