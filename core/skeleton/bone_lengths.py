"""Bone lengths for the 3D reconstruction: the table's proportions re-proportioned from the clip.

    table_lengths(height_m) -> {bone or "shoulder_width": m}
    clip_bone_lengths(xy, confidence, focal_px, principal_point, table, height_m, *, options,
                      noise_px) -> {bone or "shoulder_width": m}
    length_jitter_px(xy, *, leg_cap=True) -> (16,) px, the jitter clip_bone_lengths allows for

The key triangle's shape from the image (key_triangle_shape), each bone's projection bound over
the clip less the lift the tracks' jitter gives its quantile, left = right, scaled to the
standing height (core.skeleton.reconstruct step 2; docs/reconstruction.md, "Method", step 1).
"""

import numpy as np
from scipy.ndimage import gaussian_filter1d
from scipy.special import erfinv

from .calibrate import table_shoulder_width
from .camera import pixel_rays
from .key_triangle import KEY_INDEX, choose_key_triangles, track_key_triangle
from ..body import BONES, JOINT_INDEX, bone_lengths
from .torso_pose import choose_torso_poses

# Bones whose lengths make up the standing height (head top to ankle), and the rest of the
# height as fractions of it (core.body.REST_POSE_UNIT): ankle above the floor 0.039,
# hip joints below the pelvis joint 0.020.
STATURE_BONES = ("head", "neck", "spine")
STATURE_PAIRS = (("thigh_l", "thigh_r"), ("shin_l", "shin_r"))
STATURE_REST_FRACTION = 0.039 + 0.020
# Left/right bone pairs (their lengths are kept equal).
BONE_PAIRS = tuple((name, name[:-1] + "r") for name, _h, _t in BONES if name.endswith("_l"))
# a bone no frame shows at full length keeps at least this share of the table's length
LENGTH_FLOOR = 0.8
LEG_RATIO_FLOOR = 0.95
FACING_SHARE = 0.6
# a frame whose rise over spine is further than this share from the clip's median does not
# measure the key triangle's width
SHARE_TOLERANCE = 0.2
# with the landmark model's 3D, the key triangle's rise over the spine and its width over the
# rise are measured on this share of the frames, those where the model has the spine nearest
# the image plane (a trunk bent towards or away from the camera foreshortens its upper part, the
# rise, more than the spine, and the whole rise against the width)
SPINE_ACROSS_SHARE = 0.25
# a frame whose image trunk (pelvis to the shoulders' midpoint) over its longer leg is under
# this share of the clip's largest (its 0.95 quantile) sees the trunk end-on, bent towards or
# away from the camera by over 45 degrees, and does not measure the key triangle's shape
BROADSIDE_SHARE = 0.7
# the legs' left/right agreement (SolveOptions.leg_agreement): a pair whose two sides' clip
# lengths differ by a log ratio d keeps the weight exp(-(d / LEG_AGREEMENT_LOG)^2 / 2) on the
# clip's length, the rest on the trunk's proportion
LEG_AGREEMENT_LOG = 0.1
LEG_BONES = ("thigh", "shin")
TRUNK_BONES = ("head", "neck", "spine")
# smoothing over frames of the tracks to measure their jitter
NOISE_SIGMA_FRAMES = 2.0
# the leg joints, whose jitter length_jitter_px caps at the clip's median joint jitter
LEG_JOINTS = ("knee_l", "knee_r", "ankle_l", "ankle_r")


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


def agreeing_legs(lengths, table):
    """Leg lengths {"thigh_l", ..., "shin_r": m} for per-side clip lengths {bone: m} (table
    {bone: m}: the table's, same height): each pair at the geometric mean, weighted by how well
    its two sides agree, of the longer side and the trunk's proportion (the table's length
    times the clip's trunk, head + neck + spine, over the table's),

        w = exp(-(ln(l / r) / LEG_AGREEMENT_LOG)^2 / 2),  L = max(l, r)^w (s_trunk T)^(1 - w).

    A person's legs are equal; a knee or ankle track drifting along the leg lengthens one
    side's bound, often both (the bound is an upper quantile), and the stature's scale then
    shrinks the whole body and puts it too close. Tracks whose two sides agree (as clean 2D
    does, within a few per cent) keep their lengths."""
    trunk = (sum(lengths[name] for name in TRUNK_BONES)
             / sum(table[name] for name in TRUNK_BONES))
    out = {}
    for bone in LEG_BONES:
        left, right = lengths[f"{bone}_l"], lengths[f"{bone}_r"]
        weight = np.exp(-0.5 * (np.log(left / right) / LEG_AGREEMENT_LOG) ** 2)
        proportion = trunk * table[f"{bone}_l"]
        out[f"{bone}_l"] = out[f"{bone}_r"] = float(
            np.exp(weight * np.log(max(left, right)) + (1.0 - weight) * np.log(proportion)))
    return out


def table_lengths(height_m):
    """The table's bone lengths for a standing height, plus the key triangle's shoulder width:
    {bone or "shoulder_width": m}."""
    lengths = bone_lengths(height_m)
    lengths["shoulder_width"] = table_shoulder_width(height_m)
    return lengths


def key_triangle_shape(xy, table, quantile, confidence=None, spine_depth=None):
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
    confidence (F, 16) in [0, 1] or None (all 1): each frame's ratios weighted by the lowest
    confidence of the joints they use, so that a shoulder the tracker lost does not reshape
    the triangle. Frames whose own rise over spine is more than SHARE_TOLERANCE from the
    clip's median do not measure the width: that share is the same from any side, so such a
    frame's chest, pelvis or shoulders are off (a chest track sliding up the shirt shrinks the
    rise, widens the triangle and brings the whole body too near). Only frames that see the
    trunk broadside measure the share and the width: its image length (pelvis to the
    shoulders' midpoint) over the longer leg's at least BROADSIDE_SHARE of the clip's largest
    (a trunk seen end-on foreshortens the rise against the width, and
    a bow towards the camera set width over rise four times the body's). spine_depth (F,) or
    None: the landmark model's relative depth of the spine (core.skeleton.model_depth.
    relative_depths, NaN where it has none): of those frames, the SPINE_ACROSS_SHARE where the
    model has the spine nearest the image plane (the lowest |spine_depth|). A body hunched
    towards the camera through most of a clip (the upper trunk folding further than the spine)
    would otherwise set both from the hunch; the model's depths are loose, but their order over
    the clip tells the bent frames from the upright ones.
    """
    if confidence is None:
        confidence = np.ones(xy.shape[:2])
    key_weight = confidence[:, KEY_INDEX].min(axis=1)
    spine_weight = np.minimum(key_weight, confidence[:, [JOINT_INDEX["chest"],
                                                         JOINT_INDEX["pelvis"]]].min(axis=1))
    hips_weight = np.minimum(spine_weight, confidence[:, [JOINT_INDEX["hip_l"],
                                                          JOINT_INDEX["hip_r"]]].min(axis=1))
    key_xy = xy[:, KEY_INDEX]
    width_px = np.linalg.norm(key_xy[:, 0] - key_xy[:, 1], axis=1)
    shoulders_mid = 0.5 * (key_xy[:, 0] + key_xy[:, 1])
    rise_px = np.linalg.norm(shoulders_mid - key_xy[:, 2], axis=1)
    spine_px = np.linalg.norm(xy[:, JOINT_INDEX["chest"]] - xy[:, JOINT_INDEX["pelvis"]], axis=1)
    table_clavicle = 0.5 * (table["clavicle_l"] + table["clavicle_r"])
    table_half = 0.5 * table["shoulder_width"]
    table_rise = np.sqrt(table_clavicle ** 2 - table_half ** 2)
    frame_share = rise_px / np.maximum(spine_px, 1e-6)
    # the frames that measure the shape: the trunk seen broadside (pelvis to the shoulders'
    # midpoint, no chest track in it, over the longer leg's hip-knee-ankle, so that walking
    # towards the camera does not change it: at least BROADSIDE_SHARE of its largest), and with
    # the model's 3D the SPINE_ACROSS_SHARE of those where the model has the spine nearest the
    # image plane
    trunk_px = np.linalg.norm(shoulders_mid - xy[:, JOINT_INDEX["pelvis"]], axis=1)
    leg_px = np.max([np.linalg.norm(np.diff(xy[:, [JOINT_INDEX[f"{j}_{s}"]
                                                    for j in ("hip", "knee", "ankle")]], axis=1),
                                    axis=2).sum(axis=1)
                     for s in ("l", "r")], axis=0)
    trunk_share = trunk_px / np.maximum(leg_px, 1e-6)
    measure = trunk_share >= BROADSIDE_SHARE * np.quantile(trunk_share, 0.95)
    if spine_depth is not None:
        out_of_plane = np.where(measure, np.abs(np.nan_to_num(spine_depth, nan=1.0)), np.inf)
        measure &= out_of_plane <= np.quantile(out_of_plane[measure], SPINE_ACROSS_SHARE)
    if not np.any(spine_weight[measure] > 0):
        measure = np.ones(len(xy), dtype=bool)
    share_weight = np.where(measure, spine_weight, 0.0)
    share = weighted_quantile(frame_share, share_weight, 0.5)
    table_share = table_rise / table["spine"]
    rise = float(np.clip(share, 0.5 * table_share, 2.0 * table_share)) * table["spine"]
    hips_px = np.linalg.norm(xy[:, JOINT_INDEX["hip_l"]] - xy[:, JOINT_INDEX["hip_r"]], axis=1)
    table_hips = (table["hip_l"] + table["hip_r"]) / table["spine"]
    table_ratio = 2.0 * table_half / table_rise
    # the width only from frames whose rise keeps the clip's share of the spine (a chest or
    # pelvis track that slid shrinks or stretches the rise, and width over rise explodes)
    consistent = np.abs(frame_share / share - 1.0) <= SHARE_TOLERANCE
    if consistent.any():
        key_weight = np.where(consistent, key_weight, 0.0)
    if np.any(key_weight[measure] > 0):
        key_weight = np.where(measure, key_weight, 0.0)
    ratio = weighted_quantile(width_px / np.maximum(rise_px, 1e-6), key_weight, quantile)
    if (weighted_quantile(hips_px / np.maximum(spine_px, 1e-6), hips_weight, quantile)
            < FACING_SHARE * table_hips):
        # seen only from the side: the table's width over rise
        ratio = table_ratio
    width = float(np.clip(ratio, 0.5 * table_ratio, 2.0 * table_ratio)) * rise
    return float(np.hypot(rise, 0.5 * width)), width


def clip_bone_lengths(xy, confidence, focal_px, principal_point, table, height_m, *, options,
                      noise_px, fps=30.0, spine_depth=None):
    """Bone lengths re-proportioned from the clip: {bone or "shoulder_width": m}.

    The key triangle's shape from key_triangle_shape. Then, with the triangle at that size,
    each frame gives its depth; a bone a-b can be no shorter than the distance
    from the parent's point P_a (on its ray at the chest's depth) to the child's ray,
    |P_a| sin(angle between the rays), less the lift that the tracks' jitter (``noise_px``
    (16,) px, track_noise_px of the raw tracks) gives that quantile of a noisy bound. The
    ``quantile`` of that bound over the clip is the bone's length (never under LENGTH_FLOOR of
    the table's), left and right alike (the longer; with ``options.leg_agreement`` the legs by
    agreeing_legs); everything, the key triangle included, is then scaled
    to the standing height ``height_m`` (a uniform scale of the triangle scales every depth and
    bound alike, so one pass is exact). The key triangle
    comes from choose_key_triangles with ``options.clip_depth_choice`` (and ``p3p_seed``; with
    ``options.torso_pose`` following core.skeleton.torso_pose.choose_torso_poses' turn and depth), else
    from track_key_triangle. fps: the clip's frame rate (frames per second); spine_depth:
    key_triangle_shape's.
    """
    quantile = options.length_quantile
    clip_wide = options.clip_depth_choice and options.p3p_seed
    p3p_seed = options.p3p_seed
    shaped = dict(table)
    clavicle, shaped["shoulder_width"] = key_triangle_shape(xy, table, quantile, confidence,
                                                            spine_depth)
    shaped["clavicle_l"] = shaped["clavicle_r"] = clavicle
    if clip_wide:
        torso_axes, chest_depth = (choose_torso_poses(xy, confidence, focal_px,
                                                      principal_point, shaped, fps=fps)
                                   if options.torso_pose else (None, None))
        key = choose_key_triangles(xy, confidence, focal_px, principal_point, shaped,
                                   frame_numbers=np.arange(1, len(xy) + 1), fps=fps,
                                   torso_axes=torso_axes, chest_depth=chest_depth)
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
    legs = agreeing_legs(lengths, table) if options.leg_agreement else {}
    lengths = {**symmetric(lengths), **legs}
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


def length_jitter_px(xy, *, leg_cap=True):
    """The jitter (16,) px clip_bone_lengths allows for, from tracks xy (F, 16, 2) px:
    track_noise_px, with ``leg_cap`` (SolveOptions.leg_jitter_cap) the knees' and ankles' at
    most the clip's median over all joints. The residual about a 2-frame smoothing counts a
    limb's own swing as jitter; the legs' swing (a runner's shins and feet, the fastest and
    most abruptly turning tracks of a gait) would otherwise lift their bounds by several pixels
    and shorten the legs against the body (docs/history.md)."""
    noise = track_noise_px(xy)
    if leg_cap:
        legs = [JOINT_INDEX[name] for name in LEG_JOINTS]
        noise[legs] = np.minimum(noise[legs], np.median(noise))
    return noise
