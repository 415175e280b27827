"""3D skeleton reconstruction under perspective: tracks.json -> skeleton.json (paper section 4).

    solve(tracks, *, camera=None, height_m=1.75, options=None, progress=None) -> Skeleton3D

Steps (each addition to the paper can be switched off in ``SolveOptions`` to measure it):
1. the focal length: given (CameraSpec) or estimated from the clip (core.focal_estimate);
2. bone lengths: the subject's height times core.skeleton's proportions, then (addition)
   re-proportioned from the clip: a bone never projects longer than its length allows;
3. the key triangle: first frame by eqs 6-9 (core.calibrate), seeded by solveP3P (addition) or
   by an upright body facing the camera (the paper); later frames by eqs 10-11;
4. every other joint centre to fringe by ray-sphere intersection, the near/far choice of each
   bone decided over the whole clip (addition; core.depth_choice), with a third choice, the
   bone across the view (addition), or frame by frame (the paper);
5. (addition) a least-squares refinement over the clip (core.refine);
6. the world frame: Z up, the floor under the feet (core.world_frame).
Output: Skeleton3D, camera space (x right, y down, z forward), metres; extra carries
"world", "bone_lengths" and "focal" (how the focal length was obtained).
"""

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import gaussian_filter1d
from scipy.special import erfinv

from . import depth_choice
from .calibrate import (calibrate_first_frame, check_key_triangle, key_triangle_model,
                        table_shoulder_width)
from .camera import CameraSpec, pixel_rays
from .errors import VidmocapError
from .formats import Skeleton3D
from .key_triangle import KEY_INDEX, body_axes, choose_key_triangles, track_key_triangle
from .skeleton import BONES, JOINT_INDEX, JOINTS, KEY_TRIANGLE, bone_lengths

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
# Bones whose lengths make up the standing height (head top to ankle), and the rest of the
# height as fractions of it (core.skeleton.REST_POSE_UNIT): ankle above the floor 0.039,
# hip joints below the pelvis joint 0.020.
STATURE_BONES = ("head", "neck", "spine")
STATURE_PAIRS = (("thigh_l", "thigh_r"), ("shin_l", "shin_r"))
STATURE_REST_FRACTION = 0.039 + 0.020
# Left/right bone pairs (their lengths are kept equal).
BONE_PAIRS = tuple((name, name[:-1] + "r") for name, _h, _t in BONES if name.endswith("_l"))
MIN_DEPTH_M = 0.1
# Depth-choice costs (core.depth_choice): joint-limit weight per unit of sine beyond a slack;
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
# the in-plane choice's length shortfall scale (share of the bone's length): a cost of 1 at 3 %
IN_PLANE_SHORTFALL = 0.03
# a bone no frame shows at full length keeps at least this share of the table's length
LENGTH_FLOOR = 0.8
LEG_RATIO_FLOOR = 0.95
FACING_SHARE = 0.6
# smoothing over frames of the body's axes for the depth choice's priors, and of the tracks
# to measure their jitter
AXES_SIGMA_FRAMES = 3.0
NOISE_SIGMA_FRAMES = 2.0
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
    lengths (the standing height stays fixed); length_quantile: share of frames a bone's
    projection bound must cover; accel_sigma_m: the depth choice's acceleration scale (m/frame^2);
    leg_abduction_limit: the depth choice's cost for a leg (hip to ankle) swung outwards by more
    than asin(LEG_ABDUCTION) (else only the limits towards the midline); knee_hinge_limit: the
    depth choice's cost for a shin out of the knee's hinge plane by more than
    asin(KNEE_HINGE_TWIST) (hinge_twist);
    focal_range_px: (min, max) focal lengths searched when the focal is unknown, as multiples of
    the image's larger side; refine_max_evaluations: the refinement's residual evaluations;
    track_sigma_frames: Gaussian smoothing (frames) of the 2D tracks before the first estimate
    (0: none).
    """
    p3p_seed: bool = True
    clip_lengths: bool = True
    clip_depth_choice: bool = True
    in_plane_choice: bool = True
    refine: bool = True
    refine_lengths: bool = True
    length_quantile: float = 0.95
    accel_sigma_m: float = 0.03
    leg_abduction_limit: bool = True
    knee_hinge_limit: bool = True
    focal_range_px: tuple = (0.4, 4.0)
    refine_max_evaluations: int = 100
    track_sigma_frames: float = 1.5


def check_tracks(tracks):
    """Raise VidmocapError for tracks that cannot be reconstructed (NaNs, < 2 frames, no size)."""
    xy = np.asarray(tracks.xy, dtype=np.float64)
    if xy.ndim != 3 or xy.shape[1:] != (len(JOINTS), 2):
        raise VidmocapError(f"tracks: expected (frames, {len(JOINTS)}, 2) points, got {xy.shape}")
    if xy.shape[0] < 2:
        raise VidmocapError(f"tracks: {xy.shape[0]} frame(s); the reconstruction needs at least "
                            "two")
    bad = ~np.isfinite(xy).all(axis=2)
    if bad.any():
        t, j = np.argwhere(bad)[0]
        raise VidmocapError(f"tracks: joint {JOINTS[j]!r} on frame {int(tracks.frames[t])} is "
                            "not a number (NaN); track or key it before solving")
    conf = np.asarray(tracks.confidence, dtype=np.float64)
    if conf.shape != xy.shape[:2] or not np.isfinite(conf).all():
        raise VidmocapError("tracks: confidences must be finite, one per joint and frame")
    w, h = tracks.image_size
    if w <= 0 or h <= 0:
        raise VidmocapError("tracks: no image_size; the principal point needs it")


def stature_of(lengths, height_m):
    """Standing height (m) a set of bone lengths stands for: head top to the floor."""
    total = sum(lengths[name] for name in STATURE_BONES)
    total += sum(0.5 * (lengths[a] + lengths[b]) for a, b in STATURE_PAIRS)
    return total + STATURE_REST_FRACTION * height_m


def symmetric(lengths):
    """The lengths with each left/right pair set to the longer of the two."""
    out = dict(lengths)
    for a, b in BONE_PAIRS:
        out[a] = out[b] = max(lengths[a], lengths[b])
    return out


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


def hinge_twist(first, second, across):
    """|sine| of the angle between the second segment (F, 3) and the hinge plane of the first
    (F, 3): the plane containing the first segment normal to the part of ``across`` (F, 3; the
    hinge's nominal axis) perpendicular to it. (F,), 0 for a segment in the plane."""
    unit = first / np.maximum(np.linalg.norm(first, axis=1, keepdims=True), 1e-12)
    axis = across - np.einsum("fi,fi->f", across, unit)[:, None] * unit
    axis /= np.maximum(np.linalg.norm(axis, axis=1, keepdims=True), 1e-12)
    return np.abs(np.einsum("fi,fi->f", second, axis)) / np.maximum(
        np.linalg.norm(second, axis=1), 1e-12)


def reconstruct_joints(xy, confidence, focal_px, principal_point, lengths, *, options,
                       frame_numbers=None):
    """Every joint on every frame before refinement: (F, 16, 3) camera space m.

    The key triangle: with ``options.clip_depth_choice`` (and ``p3p_seed``) chosen over the
    clip (choose_key_triangles); else tracked by eqs 10-11 from the first frame, where with
    ``p3p_seed`` every first-frame pose is followed through the clip and the one whose skeleton
    costs least (body shape, joint limits, smooth motion) is kept, and without it the paper's
    single facing-body seed.
    """
    numbers = frame_numbers if frame_numbers is not None else np.arange(1, len(xy) + 1)
    if options.clip_depth_choice and options.p3p_seed:
        key = choose_key_triangles(xy, confidence, focal_px, principal_point, lengths,
                                   frame_numbers=numbers)
        return _joints_from_key(key, xy, confidence, focal_px, principal_point, lengths,
                                options)[0]
    model = key_triangle_model(lengths["clavicle_l"], lengths["clavicle_r"],
                               lengths["shoulder_width"])
    poses = calibrate_first_frame(xy[0, KEY_INDEX], model, focal_px, principal_point,
                                  p3p_seed=options.p3p_seed, frame=int(numbers[0]))
    best = None
    for pose in poses if options.p3p_seed else poses[:1]:
        key = track_key_triangle(xy, focal_px, principal_point, lengths,
                                 p3p_seed=options.p3p_seed, first_pose=pose)
        xyz, cost = _joints_from_key(key, xy, confidence, focal_px, principal_point, lengths,
                                     options)
        if best is None or cost < best[1]:
            best = (xyz, cost)
    return best[0]


def _joints_from_key(key, xy, confidence, focal_px, principal_point, lengths, options):
    """Centre to fringe from the key joints (F, 3, 3): ((F, 16, 3) joints m, total path cost)."""
    frames = len(xy)
    xyz = np.empty((frames, len(JOINTS), 3))
    xyz[:, KEY_INDEX] = key
    known = {name: key[:, k] for k, name in enumerate(KEY_TRIANGLE)}
    left, up = body_axes(key, smooth_frames=AXES_SIGMA_FRAMES)
    rays = pixel_rays(xy, focal_px, principal_point)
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
            path, cost = depth_choice.viterbi_second_order(states, unary,
                                                           accel_sigma_m=options.accel_sigma_m,
                                                           origin=anchor)
            total += cost
        else:
            path = depth_choice.greedy_path(states, origin=anchor)
        chosen = states[np.arange(frames), path]
        for k, (joint, _parent) in enumerate(chain):
            known[joint] = chosen[:, k]
            xyz[:, JOINT_INDEX[joint]] = chosen[:, k]
    return xyz, total


def table_lengths(height_m):
    """The table's bone lengths for a standing height, plus the key triangle's shoulder width:
    {bone or "shoulder_width": m}."""
    lengths = bone_lengths(height_m)
    lengths["shoulder_width"] = table_shoulder_width(height_m)
    return lengths


def key_triangle_shape(xy, table, quantile):
    """The key triangle's (clavicle, shoulder width), metres, from tracks xy (F, 16, 2) px.

    Its rise (chest to the shoulder line's midpoint) and the spine (pelvis to chest) both run
    along the body's up, so their image lengths keep the 3D ratio from any side (median over
    the clip, within 0.5-2 times the table's): the rise is that ratio times the table's spine.
    The width: the image width over the rise is at most the body's (the width is seen whole
    when the body faces the camera), so its ``quantile`` over the clip times the rise (within
    0.5-2 times the table's ratio), when the hips ever look frontal (their image width over the
    spine's at least FACING_SHARE of the table's on that quantile of frames); a clip seen only
    from the side cannot show the width and keeps the table's (table {bone: m}) width over rise.
    Only the shape matters downstream: clip_bone_lengths sizes every bone by the triangle.
    """
    key_xy = xy[:, KEY_INDEX]
    width_px = np.linalg.norm(key_xy[:, 0] - key_xy[:, 1], axis=1)
    rise_px = np.linalg.norm(0.5 * (key_xy[:, 0] + key_xy[:, 1]) - key_xy[:, 2], axis=1)
    spine_px = np.linalg.norm(xy[:, JOINT_INDEX["chest"]] - xy[:, JOINT_INDEX["pelvis"]], axis=1)
    table_clavicle = 0.5 * (table["clavicle_l"] + table["clavicle_r"])
    table_half = 0.5 * table["shoulder_width"]
    table_rise = np.sqrt(table_clavicle ** 2 - table_half ** 2)
    share = np.median(rise_px / np.maximum(spine_px, 1e-6))
    table_share = table_rise / table["spine"]
    rise = float(np.clip(share, 0.5 * table_share, 2.0 * table_share)) * table["spine"]
    hips_px = np.linalg.norm(xy[:, JOINT_INDEX["hip_l"]] - xy[:, JOINT_INDEX["hip_r"]], axis=1)
    table_hips = (table["hip_l"] + table["hip_r"]) / table["spine"]
    table_ratio = 2.0 * table_half / table_rise
    ratio = np.quantile(width_px / np.maximum(rise_px, 1e-6), quantile)
    if np.quantile(hips_px / np.maximum(spine_px, 1e-6), quantile) < FACING_SHARE * table_hips:
        # seen only from the side: the table's width over rise
        ratio = table_ratio
    width = float(np.clip(ratio, 0.5 * table_ratio, 2.0 * table_ratio)) * rise
    return float(np.hypot(rise, 0.5 * width)), width


def clip_bone_lengths(xy, confidence, focal_px, principal_point, table, height_m, *, options,
                      noise_px):
    """Bone lengths re-proportioned from the clip: {bone or "shoulder_width": m}.

    The key triangle's shape from key_triangle_shape. Then, with the triangle at that size,
    each frame gives its depth; a bone a-b can be no shorter than the distance
    from the parent's point P_a (on its ray at the chest's depth) to the child's ray,
    |P_a| sin(angle between the rays), less the lift that the tracks' jitter (``noise_px``
    (16,) px, track_noise_px of the raw tracks) gives that quantile of a noisy bound. The
    ``quantile`` of that bound over the clip is the bone's length (never under LENGTH_FLOOR of
    the table's), left and right alike; everything, the key triangle included, is then scaled
    to the standing height ``height_m`` (a uniform scale of the triangle scales every depth and
    bound alike, so one pass is exact). The key triangle
    comes from choose_key_triangles with ``options.clip_depth_choice`` (and ``p3p_seed``), else
    from track_key_triangle.
    """
    quantile = options.length_quantile
    clip_wide = options.clip_depth_choice and options.p3p_seed
    p3p_seed = options.p3p_seed
    shaped = dict(table)
    clavicle, shaped["shoulder_width"] = key_triangle_shape(xy, table, quantile)
    shaped["clavicle_l"] = shaped["clavicle_r"] = clavicle
    if clip_wide:
        key = choose_key_triangles(xy, confidence, focal_px, principal_point, shaped,
                                   frame_numbers=np.arange(1, len(xy) + 1))
    else:
        key = track_key_triangle(xy, focal_px, principal_point, shaped, p3p_seed=p3p_seed)
    depth = key[:, 2, 2]  # the chest's depth
    rays = pixel_rays(xy, focal_px, principal_point)
    # the one-sided normal quantile of ``quantile``: how far noise lifts the upper tail
    lift = float(np.sqrt(2.0) * erfinv(2.0 * quantile - 1.0))
    bound = {}
    for name, head, tail in BONES:
        ray_a, ray_b = rays[:, JOINT_INDEX[head]], rays[:, JOINT_INDEX[tail]]
        # |P_a| sin(theta) with P_a = ray_a * depth / ray_a.z
        sine = np.linalg.norm(np.cross(ray_a, ray_b), axis=1)
        # the bone's image length noise in metres at the chest's depth: hypot of its two ends
        noise_m = np.hypot(noise_px[JOINT_INDEX[head]], noise_px[JOINT_INDEX[tail]]) \
            * depth / focal_px
        weight = np.minimum(confidence[:, JOINT_INDEX[head]], confidence[:, JOINT_INDEX[tail]])
        bound[name] = weighted_quantile(depth / ray_a[:, 2] * sine - lift * noise_m, weight,
                                        quantile)
    lengths = {name: max(bound[name], LENGTH_FLOOR * table[name]) for name, _h, _t in BONES}
    for name in ("clavicle_l", "clavicle_r", "shoulder_width"):
        lengths[name] = shaped[name]
    lengths = symmetric(lengths)
    # thigh and shin are near equal in people: each at least LEG_RATIO_FLOOR of the other's
    # length at the table's ratio (a shin seen only foreshortened, standing, from above)
    for side in ("l", "r"):
        thigh, shin = f"thigh_{side}", f"shin_{side}"
        ratio = table[shin] / table[thigh]
        longest = max(lengths[thigh] * ratio, lengths[shin])
        lengths[thigh] = max(lengths[thigh], LEG_RATIO_FLOOR * longest / ratio)
        lengths[shin] = max(lengths[shin], LEG_RATIO_FLOOR * longest)
    # scale k with stature(k * lengths) = height: k * (stature - rest) = height - rest
    rest = STATURE_REST_FRACTION * height_m
    scale = (height_m - rest) / (stature_of(lengths, height_m) - rest)
    return {name: value * scale for name, value in lengths.items()}


def weighted_quantile(values, weights, quantile):
    """The ``quantile`` of values (N,) with weights (N,) >= 0 (all equal: np.quantile's linear
    interpolation between order statistics); no weight at all: unweighted."""
    if not np.any(weights > 0):
        weights = np.ones_like(values)
    order = np.argsort(values)
    values, weights = values[order], weights[order]
    # the weighted order statistics' positions, 0 .. 1 from the first to the last
    cumulative = np.cumsum(weights) - 0.5 * weights
    position = (cumulative - cumulative[0]) / max(cumulative[-1] - cumulative[0], 1e-12)
    return float(np.interp(quantile, position, values))


def track_noise_px(xy):
    """Per-joint jitter of 2D tracks (F, 16, 2): (16,) pixels, robust standard deviation of the
    tracks about their own smoothing (Gaussian, NOISE_SIGMA_FRAMES) per coordinate."""
    residual = xy - gaussian_filter1d(xy, NOISE_SIGMA_FRAMES, axis=0, mode="nearest")
    # 1.4826 * median absolute deviation estimates a normal standard deviation
    return 1.4826 * np.median(np.abs(residual), axis=(0, 2))


def check_in_front(xyz, frame_numbers):
    """Raise VidmocapError when a joint lies behind (or within MIN_DEPTH_M of) the camera."""
    bad = xyz[:, :, 2] < MIN_DEPTH_M
    if bad.any():
        t, j = np.argwhere(bad)[0]
        raise VidmocapError(f"frame {int(frame_numbers[t])}: joint {JOINTS[j]!r} reconstructs "
                            f"behind the camera (z = {xyz[t, j, 2]:.3f} m); check the focal "
                            "length and the key triangle")


def solve(tracks, *, camera=None, height_m=1.75, options=None, progress=None):
    """Reconstruct the 3D skeleton of a clip from its 2D tracks.

    tracks: core.formats.Tracks (F >= 2 frames, no NaNs); camera: CameraSpec or None (focal
    estimated); height_m: the subject's standing height, metres; options: SolveOptions;
    progress: callable(done, total, message). Returns Skeleton3D with xyz (F, 16, 3) camera
    space metres and extra {"world", "bone_lengths", "focal"}. Raises VidmocapError for
    degenerate input (NaNs, < 2 frames, a collinear or zero-size key triangle, joints behind
    the camera).
    """
    from .focal_estimate import estimate_focal
    from .refine import refine_clip
    from .world_frame import world_frame

    options = options or SolveOptions()
    camera = camera or CameraSpec()
    check_tracks(tracks)
    if not (np.isfinite(height_m) and 0.3 <= height_m <= 3.0):
        raise VidmocapError(f"height {height_m} m: expected a standing height between 0.3 and 3 m")
    report = progress or (lambda done, total, message="": None)
    xy = np.asarray(tracks.xy, dtype=np.float64)
    check_key_triangle(xy[0, KEY_INDEX], int(tracks.frames[0]))
    confidence = np.clip(np.asarray(tracks.confidence, dtype=np.float64), 0.0, 1.0)
    principal_point = camera.principal_point_px(tracks.image_size)
    focal_px = camera.focal_in_pixels(tracks.image_size)
    focal_info = {"focal_px": focal_px, "source": "given"}
    if focal_px is None:
        report(0, 4, "estimating the focal length")
        focal_px, focal_info = estimate_focal(xy, confidence, principal_point, tracks.image_size,
                                              height_m=height_m, options=options)
    report(1, 4, "bone lengths")
    # the first estimate works on lightly smoothed tracks (the refinement fits the raw ones)
    smooth_xy = (gaussian_filter1d(xy, options.track_sigma_frames, axis=0, mode="nearest")
                 if options.track_sigma_frames > 0 else xy)
    table = table_lengths(height_m)
    lengths = (clip_bone_lengths(smooth_xy, confidence, focal_px, principal_point, table,
                                 height_m, options=options, noise_px=track_noise_px(xy))
               if options.clip_lengths else table)
    report(2, 4, "centre to fringe")
    xyz = reconstruct_joints(smooth_xy, confidence, focal_px, principal_point, lengths,
                             options=options, frame_numbers=tracks.frames)
    check_in_front(xyz, tracks.frames)
    if options.refine:
        report(3, 4, "refining over the clip")
        xyz, lengths = refine_clip(xyz, xy, confidence, focal_px, principal_point, lengths,
                                   height_m=height_m, free_lengths=options.refine_lengths,
                                   max_evaluations=options.refine_max_evaluations)
        check_in_front(xyz, tracks.frames)
    report(4, 4, "done")
    extra = {"world": world_frame(xyz, height_m=height_m),
             "bone_lengths": {name: round(float(lengths[name]), 5) for name, _h, _t in BONES},
             "shoulder_width_m": round(float(lengths["shoulder_width"]), 5),
             "focal": focal_info}
    return Skeleton3D(frames=np.asarray(tracks.frames, dtype=np.int64), xyz=xyz,
                      focal_px=float(focal_px), principal_point=principal_point, extra=extra)
