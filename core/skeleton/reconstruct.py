"""The joints of every frame before the refinement: the key triangle, then centre to fringe.

    reconstruct_joints(xy, confidence, focal_px, principal_point, lengths, *, options, ...)
        -> (F, 16, 3) camera space, metres

The key triangle: on the first frame by eqs 6-9 (core.skeleton.calibrate), seeded by solveP3P
(addition) or by an upright body facing the camera (the paper); later frames by eqs 10-11, or
(addition) chosen over the clip, following the turn of a rigid torso fitted to all seven torso
points (core.skeleton.torso_pose). Every other joint centre to fringe by ray-sphere
intersection (section 4), the near/far choice of each bone decided over the whole clip
(addition; core.skeleton.depth_choice, with the body-shape and joint-limit costs here), with a
third choice, the bone across the view (addition), or frame by frame (the paper).
``SolveOptions`` switches each addition of the solve (core.skeleton.solve runs the whole).
"""

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import gaussian_filter1d

from . import depth_choice, model_depth
from .calibrate import calibrate_first_frame, key_triangle_model
from .camera import pixel_rays
from .key_triangle import KEY_INDEX, body_axes, choose_key_triangles, track_key_triangle
from .torso_pose import choose_torso_poses
from ..body import BONES, JOINT_INDEX, JOINTS, KEY_TRIANGLE
from ..errors import VidmocapError

# The joints beyond the key triangle, in groups whose near/far choices are decided together,
# centre to fringe: (group name, [(joint, parent), ...]).
JOINT_GROUPS = (
    ("torso", [("pelvis", "chest"), ("hip_l", "pelvis"), ("hip_r", "pelvis")]),
    ("head", [("neck", "chest"), ("head_top", "neck")]),
    ("arm_l", [("elbow_l", "shoulder_l"), ("wrist_l", "elbow_l")]),
    ("arm_r", [("elbow_r", "shoulder_r"), ("wrist_r", "elbow_r")]),
    ("leg_l", [("knee_l", "hip_l"), ("ankle_l", "knee_l")]),
    ("leg_r", [("knee_r", "hip_r"), ("ankle_r", "knee_r")]),
)
MIN_DEPTH_M = 0.1
# the weight of a zero-confidence frame in the tracks' smoothing (a joint lost on every frame
# around it is still smoothed, by its own positions)
MIN_SMOOTHING_WEIGHT = 1e-3
# Depth-choice costs (core.skeleton.depth_choice): joint-limit weight per unit of sine beyond a slack;
# elbows and knees may bend backwards by asin(slack) for free; the hip may extend (the thigh
# behind the body's plane) by asin(HIP_EXTENSION_SLACK); a limb segment may reach across the
# midline by asin(*_CROSSING); the leg (hip to ankle) may swing outwards by asin(LEG_ABDUCTION),
# about the hip's range of abduction (45 degrees); the shin leaves the knee's hinge plane (the
# plane of the thigh and the body's forward, normal to the hip line's part across the thigh) by
# at most asin(KNEE_HINGE_TWIST), about the hip's range of rotation (30 degrees); the neck and
# head lean forwards (tan of the angle off up).
LIMIT_WEIGHT = 30.0
ELBOW_SLACK = 0.05
KNEE_SLACK = 0.05
HIP_EXTENSION_SLACK = 0.45
ARM_CROSSING = 0.5
FOREARM_CROSSING = 0.6
LEG_CROSSING = 0.3
LEG_ABDUCTION = 0.7
KNEE_HINGE_TWIST = 0.5
NECK_LEAN = 0.18
# the forearm turns outwards about the upper arm (forearm_turn_out: a bent elbow's hand swung
# out to the side, the shoulder rotated outwards) by at most asin(FOREARM_TURN), 45 degrees
FOREARM_TURN = 0.7
# the in-plane choice's length shortfall scale (share of the bone's length): a cost of 1 at 3 %
IN_PLANE_SHORTFALL = 0.03
# a planted foot (SolveOptions.planted_feet): an ankle whose image moves slower than
# PLANTED_STILL_M_PER_S across the view (a swinging foot moves several m/s) keeps its distance
# from the camera, give or take PLANTED_DEPTH_SIGMA_M_PER_S (per frame: these over the frame
# rate; measured at 30 fps, 2 cm and 1 cm per frame)
PLANTED_STILL_M_PER_S = 0.6
PLANTED_DEPTH_SIGMA_M_PER_S = 0.3
# smoothing over time (seconds; 3 frames at 30 fps) of the body's axes for the depth choice's
# priors
AXES_SIGMA_S = 0.1
# The model's depth cue (SolveOptions.model_depth): the scale of its relative depth error
# (model_depth.group_cue_cost) and its weight against the hand priors' LIMIT_WEIGHT. The scale
# is the cue's own error: against the true bones of every bench render and made case, c - g has
# a robust standard deviation (1.4826 x its median absolute value) of 0.21 in our tracker's crops
# and 0.23 in crops around the true joints
MODEL_DEPTH_SIGMA = 0.2
MODEL_DEPTH_WEIGHT = 3.0
# The bone joining two joints (the pelvis is reached from the chest along the spine).
BONE_BETWEEN = {frozenset((head, tail)): name for name, head, tail in BONES}


@dataclass
class SolveOptions:
    """Tunables of ``solve``; the defaults are the full method.

    p3p_seed: seed eqs 6-9 by solveP3P (else the paper's upright facing body);
    clip_lengths: re-proportion the bones from the clip (else the table's proportions);
    clip_depth_choice: near/far choices by Viterbi over the clip (else frame by frame);
    in_plane_choice: with clip_depth_choice, a third choice per joint, its bone across the view
    (depth_choice.group_states), costing its length shortfall over IN_PLANE_SHORTFALL;
    refine: the least-squares refinement over the clip; refine_lengths: let it adjust the bone
    lengths (the standing height stays fixed); refine_knee_hinge: its soft knee hinge (the shin
    in the knee's hinge plane, core.skeleton.refine.knee_hinge_sine); length_quantile: share of frames a
    bone's projection bound must cover; accel_sigma_m_per_s2: the depth choice's acceleration scale (m/s^2; 27 is 3 cm per frame^2 at
    30 fps);
    leg_abduction_limit: the depth choice's cost for a leg (hip to ankle) swung outwards by more
    than asin(LEG_ABDUCTION) (else only the limits towards the midline); knee_hinge_limit: the
    depth choice's cost for a shin out of the knee's hinge plane by more than
    asin(KNEE_HINGE_TWIST) (hinge_twist); leg_jitter_cap: the bone lengths allow for the knees'
    and ankles' track jitter only up to the clip's median joint jitter
    (core.skeleton.bone_lengths.length_jitter_px; else each joint's own); leg_agreement: a leg pair whose
    two sides' clip lengths disagree leans towards the trunk's proportion of the table
    (core.skeleton.bone_lengths.agreeing_legs; else the longer side); planted_feet: the legs' depth
    choice keeps an ankle whose image stands still at its distance from the camera
    (group_step_cost);
    focal_range_px: (min, max) focal lengths searched when the focal is unknown, as multiples of
    the image's larger side; refine_max_evaluations: the refinement's residual evaluations;
    track_sigma_s: Gaussian smoothing (seconds) of the 2D tracks before the first estimate,
    weighted by confidence (presmooth_tracks; 0: none); torso_repair: torso points the tracker
    lost (too far from their neighbour, or an upside-down key triangle) predicted from their
    neighbours before everything else (core.skeleton.torso_repair); torso_pose: with clip_depth_choice
    (and p3p_seed), the key triangle's choice over the clip also follows the turn of a rigid
    torso fitted to all seven torso points (core.skeleton.torso_pose); model_depth: where the tracks
    carry the landmark model's 3D (Tracks.model_xyz), its relative depth of each bone is a
    likelihood in the depth choice (core.skeleton.model_depth; tracks without it solve as without this);
    refine_model_depth: with model_depth, the same cue as a soft prior in the refinement, and on
    tracked 2D the model's depth of each joint behind the pelvis (core.skeleton.refine,
    cue_prior).
    """
    p3p_seed: bool = True
    clip_lengths: bool = True
    clip_depth_choice: bool = True
    in_plane_choice: bool = True
    refine: bool = True
    refine_lengths: bool = True
    refine_knee_hinge: bool = True
    length_quantile: float = 0.95
    accel_sigma_m_per_s2: float = 27.0
    leg_abduction_limit: bool = True
    knee_hinge_limit: bool = True
    leg_jitter_cap: bool = True
    leg_agreement: bool = True
    planted_feet: bool = True
    focal_range_px: tuple = (0.4, 4.0)
    refine_max_evaluations: int = 100
    track_sigma_s: float = 0.05
    torso_repair: bool = True
    torso_pose: bool = True
    model_depth: bool = True
    refine_model_depth: bool = True


def _group_unary(name, states, known, left, up, *, leg_abduction=True, knee_hinge=True):
    """Per-frame cost of each state of a group (F, S): body shape and joint limits
    (``leg_abduction``, ``knee_hinge``: with the legs' abduction and knee-hinge limits,
    SolveOptions.leg_abduction_limit and knee_hinge_limit)."""
    if name == "torso":
        pelvis, hip_l, hip_r = states[:, :, 0], states[:, :, 1], states[:, :, 2]
        spine = known["chest"][:, None] - pelvis
        # the spine along the body's up, the hip line along the shoulder line
        return (10.0 * depth_choice.alignment_cost(spine, up)
                + 10.0 * depth_choice.alignment_cost(hip_l - hip_r, left))
    if name == "head":
        neck, head_top = states[:, :, 0], states[:, :, 1]
        # neck and head lean forwards of the body's up (about 10 degrees)
        ahead = up + NECK_LEAN * np.cross(left, up)
        return (10.0 * depth_choice.alignment_cost(neck - known["chest"][:, None], ahead)
                + 10.0 * depth_choice.alignment_cost(head_top - neck, ahead))
    side = name[-1]
    # towards the limb's own side of the body: +left for the left limbs, -left for the right
    outwards = left if side == "l" else -left
    count = states.shape[1]
    cost = np.zeros(states.shape[:2])
    for s in range(count):
        middle, end = states[:, s, 0], states[:, s, 1]
        if name.startswith("arm"):
            root = known[f"shoulder_{side}"]
            # elbows flex forwards: bend sine about the body's left is negative; above the slack
            # the elbow would bend backwards
            bend = depth_choice.bend_sine(root, middle, end, left)
            cost[:, s] = LIMIT_WEIGHT * np.maximum(bend - ELBOW_SLACK, 0.0)
            # a forearm may reach further across (a hand to the chest or the head)
            segments = ((root, middle, ARM_CROSSING), (middle, end, FOREARM_CROSSING))
            # the hand does not swing far out to the side of a bent elbow (the mirror image of
            # a forearm seen across the view)
            cost[:, s] += LIMIT_WEIGHT * np.maximum(
                forearm_turn_out(middle - root, end - middle, outwards) - FOREARM_TURN, 0.0)
        else:
            root = known[f"hip_{side}"]
            hips = known["hip_l"] - known["hip_r"]
            hips /= np.maximum(np.linalg.norm(hips, axis=1, keepdims=True), 1e-12)
            outwards = hips if side == "l" else -hips
            # knees flex backwards: bend sine about the hips' left is positive
            bend = depth_choice.bend_sine(root, middle, end, hips)
            cost[:, s] = LIMIT_WEIGHT * np.maximum(-bend - KNEE_SLACK, 0.0)
            # the hip extends backwards only so far (the thigh behind the body's plane)
            thigh = middle - root
            ahead = np.einsum("fi,fi->f", thigh, np.cross(hips, up)) / np.maximum(
                np.linalg.norm(thigh, axis=1), 1e-12)
            cost[:, s] += LIMIT_WEIGHT * np.maximum(-ahead - HIP_EXTENSION_SLACK, 0.0)
            segments = ((root, middle, LEG_CROSSING), (middle, end, LEG_CROSSING))
            if leg_abduction:
                # the foot does not swing far out to the side (abduction limit)
                leg = end - root
                lateral = np.einsum("fi,fi->f", leg, outwards) / np.maximum(
                    np.linalg.norm(leg, axis=1), 1e-12)
                cost[:, s] += LIMIT_WEIGHT * np.maximum(lateral - LEG_ABDUCTION, 0.0)
            if knee_hinge:
                # the shin swings in the knee's hinge plane, give or take the hip's rotation
                cost[:, s] += LIMIT_WEIGHT * np.maximum(
                    hinge_twist(thigh, end - middle, hips) - KNEE_HINGE_TWIST, 0.0)
        # the limb does not reach far across the body's midline (adduction limit)
        for a, b, crossing in segments:
            lateral = np.einsum("fi,fi->f", b - a, outwards) / np.maximum(
                np.linalg.norm(b - a, axis=1), 1e-12)
            cost[:, s] += LIMIT_WEIGHT * np.maximum(-lateral - crossing, 0.0)
    return cost


def group_step_cost(name, states, rays, known, weight, *, planted_feet=True, fps=30.0):
    """Frame-to-frame costs (F, S, S) of a group's states (F, S, K, 3) for the Viterbi, or None:
    for a leg with ``planted_feet`` (SolveOptions.planted_feet), depth_choice.planted_step_cost
    of its ankle (rays {joint: (F, 3)}, known {joint: (F, 3)} with the hip) times the group's
    confidence weight (F,); fps: the clip's frame rate (frames per second)."""
    if not (planted_feet and name.startswith("leg")):
        return None
    side = name[-1]
    cost = depth_choice.planted_step_cost(states[:, :, 1], rays[f"ankle_{side}"],
                                          known[f"hip_{side}"],
                                          still_m=PLANTED_STILL_M_PER_S / fps,
                                          sigma_m=PLANTED_DEPTH_SIGMA_M_PER_S / fps)
    return weight[:, None, None] * cost


def forearm_turn_out(upper, fore, outwards):
    """How far forearms (F, 3) turn outwards about their upper arms (F, 3): the unit forearm's
    component along the part of ``outwards`` (F, 3, unit: the limb's own side of the body)
    perpendicular to the unit upper arm. (F,) in [-1, 1]: 0 for a forearm in the plane of the
    upper arm and the body's forward, 1 for a hand pointing straight out to the side from a
    hanging upper arm (the shoulder rotated outwards 90 degrees, the elbow bent 90); an upper
    arm raised to the side leaves little of ``outwards`` across it, so a waving forearm above
    it stays near 0."""
    u = upper / np.maximum(np.linalg.norm(upper, axis=1, keepdims=True), 1e-12)
    f = fore / np.maximum(np.linalg.norm(fore, axis=1, keepdims=True), 1e-12)
    across = outwards - np.einsum("fi,fi->f", outwards, u)[:, None] * u
    return np.einsum("fi,fi->f", f, across)


def hinge_twist(first, second, across):
    """|sine| of the angle between the second segment (F, 3) and the hinge plane of the first
    (F, 3): the plane containing the first segment normal to the part of ``across`` (F, 3; the
    hinge's nominal axis) perpendicular to it (depth_choice.hinge_sine). (F,), 0 for a segment
    in the plane."""
    return np.abs(depth_choice.hinge_sine(first, second, across))


def reconstruct_joints(xy, confidence, focal_px, principal_point, lengths, *, options,
                       frame_numbers=None, fps=30.0, cue=None):
    """Every joint on every frame before refinement: (F, 16, 3) camera space m.

    The key triangle: with ``options.clip_depth_choice`` (and ``p3p_seed``) chosen over the
    clip (choose_key_triangles, with ``options.torso_pose`` following the torso's turn); else tracked by eqs 10-11 from the first frame, where with
    ``p3p_seed`` every first-frame pose is followed through the clip and the one whose skeleton
    costs least (body shape, joint limits, smooth motion) is kept, and without it the paper's
    single facing-body seed. fps: the clip's frame rate (frames per second); cue: None or the
    landmark model's core.skeleton.model_depth.ModelCue, used by the clip-wide choices.
    """
    numbers = frame_numbers if frame_numbers is not None else np.arange(1, len(xy) + 1)
    if options.clip_depth_choice and options.p3p_seed:
        torso_axes, chest_depth = (choose_torso_poses(xy, confidence, focal_px,
                                                      principal_point, lengths, fps=fps, cue=cue)
                                   if options.torso_pose else (None, None))
        key = choose_key_triangles(xy, confidence, focal_px, principal_point, lengths,
                                   frame_numbers=numbers, fps=fps, torso_axes=torso_axes,
                                   cue=cue, chest_depth=chest_depth)
        return _joints_from_key(key, xy, confidence, focal_px, principal_point, lengths,
                                options, fps=fps, cue=cue)[0]
    model = key_triangle_model(lengths["clavicle_l"], lengths["clavicle_r"],
                               lengths["shoulder_width"])
    poses = calibrate_first_frame(xy[0, KEY_INDEX], model, focal_px, principal_point,
                                  p3p_seed=options.p3p_seed, frame=int(numbers[0]))
    best = None
    for pose in poses if options.p3p_seed else poses[:1]:
        key = track_key_triangle(xy, focal_px, principal_point, lengths,
                                 p3p_seed=options.p3p_seed, first_pose=pose)
        xyz, cost = _joints_from_key(key, xy, confidence, focal_px, principal_point, lengths,
                                     options, fps=fps)
        if best is None or cost < best[1]:
            best = (xyz, cost)
    return best[0]


def _joints_from_key(key, xy, confidence, focal_px, principal_point, lengths, options, *,
                     fps=30.0, cue=None):
    """Centre to fringe from the key joints (F, 3, 3): ((F, 16, 3) joints m, total path cost);
    cue: None or a core.skeleton.model_depth.ModelCue (reconstruct_joints)."""
    frames = len(xy)
    xyz = np.empty((frames, len(JOINTS), 3))
    xyz[:, KEY_INDEX] = key
    known = {name: key[:, k] for k, name in enumerate(KEY_TRIANGLE)}
    left, up = body_axes(key, smooth_frames=AXES_SIGMA_S * fps)
    rays = pixel_rays(xy, focal_px, principal_point)
    if cue is not None and options.clip_depth_choice:
        # the model's reading of each frame turned to the solved torso's (model_depth)
        cue_depth = cue.depth * model_depth.frame_reflection(cue.torso, key)[:, None]
        body_ray = key[:, 2] / np.linalg.norm(key[:, 2], axis=1, keepdims=True)
    total = 0.0
    for name, chain in JOINT_GROUPS:
        joint_rays = {joint: rays[:, JOINT_INDEX[joint]] for joint, _parent in chain}
        bone_length = {joint: lengths[BONE_BETWEEN[frozenset((joint, parent))]]
                       for joint, parent in chain}
        in_plane = options.clip_depth_choice and options.in_plane_choice
        states, shortfall = depth_choice.group_states(joint_rays, known, chain, bone_length,
                                                      in_plane=in_plane)
        anchor = known[chain[0][1]]
        if options.clip_depth_choice:
            weight = confidence[:, [JOINT_INDEX[j] for j, _p in chain]].mean(axis=1)
            unary = weight[:, None] * (
                _group_unary(name, states, known, left, up,
                             leg_abduction=options.leg_abduction_limit,
                             knee_hinge=options.knee_hinge_limit)
                + shortfall / IN_PLANE_SHORTFALL ** 2)
            if cue is not None:
                unary = unary + MODEL_DEPTH_WEIGHT * cue.weight[:, None] * model_depth.group_cue_cost(
                    states, chain, known, cue_depth, body_ray, sigma=MODEL_DEPTH_SIGMA)
            step = group_step_cost(name, states, joint_rays, known, weight,
                                   planted_feet=options.planted_feet, fps=fps)
            # an acceleration a over one frame of dt = 1 / fps moves a joint by a dt^2
            accel_sigma_m = options.accel_sigma_m_per_s2 / fps ** 2
            path, cost = depth_choice.viterbi_second_order(states, unary,
                                                           accel_sigma_m=accel_sigma_m,
                                                           origin=anchor, step_cost=step)
            total += cost
        else:
            path = depth_choice.greedy_path(states, origin=anchor)
        chosen = states[np.arange(frames), path]
        for k, (joint, _parent) in enumerate(chain):
            known[joint] = chosen[:, k]
            xyz[:, JOINT_INDEX[joint]] = chosen[:, k]
    return xyz, total


def presmooth_tracks(xy, confidence, sigma_frames):
    """Tracks xy (F, 16, 2) px smoothed over frames by a Gaussian of ``sigma_frames`` (0: as
    they are), each frame weighted by its confidence (F, 16) in [0, 1], so that a joint the
    tracker lost (low confidence) does not drag its confident neighbours: (F, 16, 2) px."""
    if sigma_frames <= 0:
        return xy
    weight = np.maximum(confidence, MIN_SMOOTHING_WEIGHT)[..., None]
    return (gaussian_filter1d(weight * xy, sigma_frames, axis=0, mode="nearest")
            / gaussian_filter1d(np.broadcast_to(weight, xy.shape), sigma_frames, axis=0,
                                mode="nearest"))


def check_in_front(xyz, frame_numbers):
    """Raise VidmocapError when a joint lies behind (or within MIN_DEPTH_M of) the camera."""
    bad = xyz[:, :, 2] < MIN_DEPTH_M
    if bad.any():
        t, j = np.argwhere(bad)[0]
        raise VidmocapError(f"frame {int(frame_numbers[t])}: joint {JOINTS[j]!r} reconstructs "
                            f"behind the camera (z = {xyz[t, j, 2]:.3f} m); check the focal "
                            "length and the key triangle")
