"""The shoulders-chest key triangle on every frame of a clip (paper section 4, eqs 6-11).

The paper: frame one calibrated by eqs 6-9 (core.skeleton.calibrate), each later frame by eqs 10-11
from the one before (track_key_triangle). The addition: every frame's closed-form poses
(solveP3P) chosen over the whole clip by Viterbi, then kept rigid and smoothed
(choose_key_triangles). Camera space: metres, x right, y down, z forward; rows of a key
triangle are KEY_TRIANGLE's joints (shoulder_l, shoulder_r, chest).
"""

import numpy as np
from scipy.ndimage import gaussian_filter1d, median_filter
from scipy.spatial.transform import Rotation

from . import depth_choice, model_depth
from .calibrate import (KEY_LINES, calibrate_first_frame, key_triangle_model, triangle_candidates,
                        triangle_from_previous)
from ..body import JOINT_INDEX, KEY_TRIANGLE

KEY_INDEX = [JOINT_INDEX[name] for name in KEY_TRIANGLE]
# smoothing over time of the key triangle's depth (median, Gaussian) and turn, in seconds
# (15, 3 and 2 frames at 30 fps)
DEPTH_MEDIAN_S = 0.5
DEPTH_SIGMA_S = 0.1
# with the seven-point torso's depth (core.skeleton.torso_pose): the Gaussian (seconds) over
# which the triangle's depth sets the level, the torso's giving the changes from frame to frame
# (the rigid torso's own level is off wherever the person's trunk is not its proportions, and
# shifts only slowly as the trunk bends; 1-5 s measured alike, 0.5 s let the triangle's drift
# back in)
RATIO_SIGMA_S = 2.0
TURN_SMOOTH_S = 2.0 / 30.0
# key-triangle choice: weights of an upright body (per unit of 1 - cos) and of the limbs' 2D
# bends, and the scale of the body axes' second difference, rad/s^2 (0.1 per frame^2 at 30 fps)
UPRIGHT_WEIGHT = 2.0
FACING_WEIGHT = 10.0
TURN_SIGMA_RAD_PER_S2 = 90.0
# The turn's second difference goes through a Cauchy loss from this many of its scales on (as the
# refinement's reprojection does). A body turning right round passes between the key triangle's
# two readings (towards or away from the camera on the shoulder side) where it faces the camera
# or faces away. There the two readings meet only if the triangle's proportions are exact; with
# the clip's proportions a few per cent off they stay tens of degrees apart. A quadratic cost
# then makes the crossing dearer than reading the spin as a turn back and forth, whatever the
# limbs' bends and the model's torso say. A bounded crossing lets them decide.
TURN_ROBUST = 3.0
# with the torso's axes (core.skeleton.torso_pose): the weight of a key-triangle pose turned away from
# them, per unit of 1 - cos of the angle between the two (a pose turned 180 degrees costs 20)
TORSO_WEIGHT = 10.0
# the landmark model's torso cue (core.skeleton.model_depth.torso_cue_cost): its weight and the scale of
# its relative depth error
TORSO_CUE_WEIGHT = 5.0
TORSO_CUE_SIGMA = 0.3


def track_key_triangle(xy, focal_px, principal_point, lengths, *, p3p_seed=True, frame_numbers=None,
                       first_pose=None):
    """The key joints on every frame: (F, 3, 3) camera space m, rows as KEY_TRIANGLE.

    Frame one by ``first_pose`` (R, t) or the first of calibrate_first_frame (eqs 6-9); each
    later frame by eqs 10-11 from the one before; with ``p3p_seed`` a frame where eqs 10-11
    cannot close the triangle takes the closed-form solution nearest to the previous frame.
    """
    frames = len(xy)
    numbers = frame_numbers if frame_numbers is not None else np.arange(1, frames + 1)
    model = key_triangle_model(lengths["clavicle_l"], lengths["clavicle_r"],
                               lengths["shoulder_width"])
    sides = np.array([np.linalg.norm(model[a] - model[b]) for a, b in KEY_LINES])
    key_xy = xy[:, KEY_INDEX]
    if first_pose is None:
        first_pose = calibrate_first_frame(key_xy[0], model, focal_px, principal_point,
                                           p3p_seed=p3p_seed, frame=int(numbers[0]))[0]
    rotation, translation = first_pose
    out = np.empty((frames, 3, 3))
    out[0] = model @ rotation.T + translation
    for t in range(1, frames):
        # eq 10: rays with z = 1 through the key joints' pixels
        rays = np.concatenate([(key_xy[t] - principal_point) / focal_px, np.ones((3, 1))], axis=1)
        points, error = triangle_from_previous(rays, out[t - 1], sides)
        if p3p_seed and error > 1e-3 * sides.max():
            candidates = triangle_candidates(key_xy[t], model, focal_px, principal_point)
            if candidates:
                points = min(candidates, key=lambda c: np.linalg.norm(c - out[t - 1]))
        out[t] = points
    return out


def body_axes(key, smooth_frames=0.0):
    """Per-frame unit (left, up) of the body from the key triangle (F, 3, 3): two (F, 3).

    ``smooth_frames`` > 0: the axes are first smoothed over frames by a Gaussian of that
    sigma (a body turns slowly; a small image triangle turns noisily).
    """
    left = key[:, 0] - key[:, 1]
    up = 0.5 * (key[:, 0] + key[:, 1]) - key[:, 2]
    left /= np.maximum(np.linalg.norm(left, axis=1, keepdims=True), 1e-12)
    up /= np.maximum(np.linalg.norm(up, axis=1, keepdims=True), 1e-12)
    if smooth_frames > 0:
        left = gaussian_filter1d(left, smooth_frames, axis=0, mode="nearest")
        up = gaussian_filter1d(up, smooth_frames, axis=0, mode="nearest")
    left /= np.maximum(np.linalg.norm(left, axis=1, keepdims=True), 1e-12)
    up -= np.einsum("fi,fi->f", up, left)[:, None] * left
    up /= np.maximum(np.linalg.norm(up, axis=1, keepdims=True), 1e-12)
    return left, up


def smooth_turns(rotations, fps):
    """Rotations (F, 3, 3) turned smoothly over a clip at ``fps`` frames per second: a
    Gaussian of TURN_SMOOTH_S on their quaternions. (F, 3, 3)."""
    quaternions = Rotation.from_matrix(rotations).as_quat()
    # one hemisphere, so that neighbouring quaternions average into neighbouring turns
    for t in range(1, len(quaternions)):
        if quaternions[t] @ quaternions[t - 1] < 0:
            quaternions[t] = -quaternions[t]
    quaternions = gaussian_filter1d(quaternions, TURN_SMOOTH_S * fps, axis=0, mode="nearest")
    return Rotation.from_quat(quaternions).as_matrix()


def smooth_key_triangles(key, model, chest_rays, fps, chest_depth=None):
    """The key triangle kept rigid and moved smoothly over the clip: (F, 3, 3) camera space m.

    A small image triangle gives a noisy pose (2 px on a 20 px shoulder line is 10 % of its
    depth and many degrees of its turn), while a body turns and moves slowly. Each frame's pose
    (R, chest) is fitted to its triangle (Kabsch, model (3, 3) in the body frame); the chest's
    depth goes through a running median (DEPTH_MEDIAN_S) and a Gaussian (DEPTH_SIGMA_S), the
    rotations through smooth_turns; the chest stays on its pixel's ray (chest_rays (F, 3),
    z = 1). fps: the clip's frame rate (frames per second); chest_depth (F,) m or None: the
    seven-point torso's chest depth (core.skeleton.torso_pose), steadier than the triangle's
    under a few pixels of slow drift but off by the rigid torso's proportions; then the depth
    is z_torso exp(G * log(z_triangle / z_torso)), G a Gaussian of RATIO_SIGMA_S, before the
    same smoothing.
    """
    frames = len(key)
    rotations = np.empty((frames, 3, 3))
    centred_model = model - model.mean(axis=0)
    for t in range(frames):
        u, _s, vt = np.linalg.svd((key[t] - key[t].mean(axis=0)).T @ centred_model)
        rotations[t] = u @ np.diag([1.0, 1.0, np.sign(np.linalg.det(u @ vt))]) @ vt
    rotations = smooth_turns(rotations, fps)
    median_frames = min(max(1, round(DEPTH_MEDIAN_S * fps)), frames)
    depth = key[:, 2, 2]
    if chest_depth is not None:
        # z = z_torso exp(G * log(z_triangle / z_torso)): the torso's changes, the triangle's level
        level = gaussian_filter1d(np.log(depth / chest_depth), RATIO_SIGMA_S * fps,
                                  mode="nearest")
        depth = chest_depth * np.exp(level)
    depth = median_filter(depth, size=median_frames, mode="nearest")
    depth = gaussian_filter1d(depth, DEPTH_SIGMA_S * fps, mode="nearest")
    chest = chest_rays * depth[:, None]
    return np.einsum("fij,kj->fki", rotations, model) + chest[:, None, :]


def limb_facing_cost(xy, key, confidence):
    """Per-frame cost (F,) of a key-triangle pose from the 2D bends of knees and elbows.

    A knee bends one way about the body's left axis, an elbow the other (core.skeleton.depth_choice):
    (thigh x shin) . left > 0, (upper arm x forearm) . left < 0. When the left axis has a
    component along the view, the image's own bend (the z of the cross product of the 2D bone
    vectors, camera axes) must agree in sign with it; a pose that makes a clearly bent 2D limb
    bend backwards costs that limb's normalised 2D bend.
    """
    left, _up = body_axes(key)
    cost = np.zeros(len(xy))
    for a, b, c, sign in (("hip_l", "knee_l", "ankle_l", 1.0), ("hip_r", "knee_r", "ankle_r", 1.0),
                          ("shoulder_l", "elbow_l", "wrist_l", -1.0),
                          ("shoulder_r", "elbow_r", "wrist_r", -1.0)):
        first = xy[:, JOINT_INDEX[b]] - xy[:, JOINT_INDEX[a]]
        second = xy[:, JOINT_INDEX[c]] - xy[:, JOINT_INDEX[b]]
        bend = (first[:, 0] * second[:, 1] - first[:, 1] * second[:, 0]) / np.maximum(
            np.linalg.norm(first, axis=1) * np.linalg.norm(second, axis=1), 1e-9)
        weight = confidence[:, [JOINT_INDEX[a], JOINT_INDEX[b], JOINT_INDEX[c]]].min(axis=1)
        cost += weight * np.maximum(-sign * bend * left[:, 2], 0.0)
    return cost


def choose_body_turn(keys, unary, xy, confidence, *, fps, torso_axes=None, cue=None):
    """The candidate chosen on every frame: path (F,) int into keys (F, S, 3, 3), candidate
    key triangles in camera space m, given their own costs unary (F, S).

    Viterbi (core.skeleton.depth_choice) with, per candidate, an upright body (UPRIGHT_WEIGHT), the
    limbs' 2D bends (limb_facing_cost, FACING_WEIGHT) and, with ``torso_axes`` (F, 3, 3), the
    turn away from them (TORSO_WEIGHT); between frames the second difference of the body's
    axes (TURN_SIGMA_RAD_PER_S2 at ``fps`` frames per second, robust from TURN_ROBUST of it).
    xy (F, 16, 2) px, confidence (F, 16); cue: None or a core.skeleton.model_depth.ModelCue, whose torso cue costs each candidate
    (core.skeleton.model_depth.torso_cue_cost, TORSO_CUE_WEIGHT).
    """
    unary = unary.copy()
    axes = np.empty_like(keys)
    for s in range(keys.shape[1]):
        left, up = body_axes(keys[:, s])
        axes[:, s] = np.stack([left, up, np.cross(left, up)], axis=1)
        # upright: the body's up against the image's up (-y)
        unary[:, s] += UPRIGHT_WEIGHT * (1.0 + up[:, 1])
        unary[:, s] += FACING_WEIGHT * limb_facing_cost(xy, keys[:, s], confidence)
        if torso_axes is not None:
            # the angle between two frames of axes: trace(A B^T) = 1 + 2 cos(angle)
            cosine = 0.5 * (np.einsum("fij,fij->f", axes[:, s], torso_axes) - 1.0)
            unary[:, s] += TORSO_WEIGHT * (1.0 - cosine)
    if cue is not None:
        unary += TORSO_CUE_WEIGHT * cue.weight[:, None] * model_depth.torso_cue_cost(
            keys, cue.torso, sigma=TORSO_CUE_SIGMA)
    # continuity of the body's turn, not of the joints' positions: a small image triangle's
    # depth jitters by tens of centimetres from frame to frame, its turn much less; a turn's
    # angular acceleration a over one frame of dt = 1 / fps turns the axes by a dt^2
    path, _cost = depth_choice.viterbi_second_order(axes, unary,
                                                    accel_sigma_m=TURN_SIGMA_RAD_PER_S2 / fps ** 2,
                                                    robust=TURN_ROBUST)
    return path


def choose_key_triangles(xy, confidence, focal_px, principal_point, lengths, *, frame_numbers,
                         fps=30.0, torso_axes=None, cue=None, chest_depth=None):
    """The key triangle on every frame chosen over the whole clip: (F, 3, 3) camera space m.

    Candidates per frame: every closed-form pose (solveP3P), or, on a frame without one, each
    of the previous frame's candidates carried over by eqs 10-11. Viterbi over them
    (core.skeleton.depth_choice) with per-frame costs: an upright body and limb_facing_cost, with
    ``torso_axes`` (F, 3, 3; rows left, up, forwards, core.skeleton.torso_pose.choose_torso_poses) the
    turn away from them (TORSO_WEIGHT), and the second difference of the body's axes between
    frames; then smooth_key_triangles (with ``chest_depth`` (F,) m, the torso's, as the
    chest's depth). fps: the clip's frame rate (frames per second); cue: None or a
    core.skeleton.model_depth.ModelCue (choose_body_turn).
    """
    model = key_triangle_model(lengths["clavicle_l"], lengths["clavicle_r"],
                               lengths["shoulder_width"])
    sides = np.array([np.linalg.norm(model[a] - model[b]) for a, b in KEY_LINES])
    key_xy = xy[:, KEY_INDEX]
    first = [model @ r.T + t for r, t in calibrate_first_frame(
        key_xy[0], model, focal_px, principal_point, frame=int(frame_numbers[0]))]
    per_frame = [first]
    for t in range(1, len(xy)):
        found = triangle_candidates(key_xy[t], model, focal_px, principal_point)
        if not found:
            rays = np.concatenate([(key_xy[t] - principal_point) / focal_px, np.ones((3, 1))],
                                  axis=1)
            found = [triangle_from_previous(rays, previous, sides)[0]
                     for previous in per_frame[-1]]
        per_frame.append(found)
    count = max(len(c) for c in per_frame)
    states = np.empty((len(xy), count, 3, 3))
    unary = np.zeros((len(xy), count))
    for t, found in enumerate(per_frame):
        for s in range(count):
            states[t, s] = found[min(s, len(found) - 1)]
            # padding repeats the last candidate at a prohibitive cost
            unary[t, s] = 0.0 if s < len(found) else 1e6
    path = choose_body_turn(states, unary, xy, confidence, fps=fps, torso_axes=torso_axes,
                            cue=cue)
    chest_rays = np.concatenate([(key_xy[:, 2] - principal_point) / focal_px,
                                 np.ones((len(xy), 1))], axis=1)
    return smooth_key_triangles(states[np.arange(len(xy)), path], model, chest_rays, fps,
                                chest_depth)
