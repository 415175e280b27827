"""Foot contact: find when each foot is planted and pin it there, without sliding or sinking.

Works on world joints (F, 16, 3), metres, Z up, before an armature is keyed (or, through
``leg_cleaner``, on a retargeted rig's legs). Only the knees and ankles move: the hips, the
pelvis, the trunk and the arms are left as they are.

Detection, per foot, from the ankle path (the skeleton has no toes):
    height  h(f) = z(f) - z_local(f)           (z_local: the floor under the feet near f, the
                                                low percentile of both ankles over 1.5 s)
    speed   v(f) = |d(x, y)/dt|                 (central differences of the path smoothed over
                                                ``SMOOTH_S`` seconds, metres per second)
    contact starts when h < h_enter and v < v_enter and ends when h > h_exit or v > v_exit
(hysteresis: the exit thresholds are looser), contacts shorter than ``MIN_FRAMES`` are
dropped, and each contact grows over the neighbouring frames that stay below h_exit and move
less than v_exit towards it (smoothing lags at landing and lift-off). Thresholds are fractions
of the leg length L (hip to knee to ankle), so they suit any body size. On a noisy solve,
where those absolute thresholds find (almost) no stance, a foot is decided by comparing it
with the other one instead: planted while it is near the local floor and the slower (or
the lower) of the two by far (``detect_contacts``). z_floor, the floor the clean-up holds
the ankles above, is the 5th percentile of both ankles' heights unless given.

Clean-up, per contact: the ankle is held at one anchor (the median of its path over the contact,
never below z_floor, moved to a nearby point the leg reaches from every hip position of the
contact), blended back to its own path over ``BLEND_S`` seconds either side; no ankle goes below
z_floor on any frame. The knee then follows by two-bone inverse kinematics in the
plane of hip, ankle and the original knee, so thigh and shin keep their lengths:
    a = (L1^2 - L2^2 + d^2) / (2 d),  r = sqrt(L1^2 - a^2),  knee = hip + a u + r n       (F1)
with d = |ankle - hip|, u = (ankle - hip) / d and n the unit bend direction. An anchor the leg
cannot reach (d > L1 + L2) is approached as far as the leg goes.
"""

from dataclasses import dataclass

import numpy as np

from ..errors import VidmocapError
from ..body import JOINT_INDEX

_LEGS = (("hip_l", "knee_l", "ankle_l"), ("hip_r", "knee_r", "ankle_r"))


# The fixed tunables of detection and clean-up. Heights are fractions of the leg length L and
# speeds L per second, so they suit any body size.
# the absolute test (clean motion): a contact starts below HEIGHT_ENTER L over the local floor
# and SPEED_ENTER L/s, and lasts while within the looser exits (hysteresis: a planted ankle's
# jitter does not break its contact)
HEIGHT_ENTER, HEIGHT_EXIT = 0.03, 0.05
SPEED_ENTER, SPEED_EXIT = 0.30, 0.60
# contacts shorter than MIN_FRAMES frames or MIN_S seconds are dropped (a swing's slow turn is
# not a stance)
MIN_FRAMES = 3
MIN_S = 0.15
# the pinned ankle blends back into its own path over this many seconds either side (no jump)
BLEND_S = 0.1
# ankle speeds are taken on the path smoothed over this many seconds (against per-frame noise)
SMOOTH_S = 0.1
# the local floor: this percentile of both ankles' heights over a centred FLOOR_WINDOW_S window
# (a solved floor drifts; the planted foot is the lowest nearby); over the whole clip it is also
# z_floor, the height no ankle goes below
FLOOR_PERCENTILE = 5.0
FLOOR_WINDOW_S = 1.5
# the relative test (a noisy solve) decides a foot the absolute test finds planted on less than
# this share of the clip's frames
RELATIVE_BELOW_SHARE = 0.15
# its height limits: RELATIVE_NOISE_* x the stance height's spread sigma_h, held within
# [HEIGHT_*, RELATIVE_HEIGHT_*] L (above the noise, never above a swing's height)
RELATIVE_NOISE_ENTER, RELATIVE_NOISE_EXIT = 3.0, 4.0
RELATIVE_HEIGHT_ENTER, RELATIVE_HEIGHT_EXIT = 0.15, 0.20
# planted while slower than this share of the other foot's speed (in a walk or a run the
# planted foot is the slower by far) ...
RELATIVE_SPEED_ENTER, RELATIVE_SPEED_EXIT = 0.4, 0.6
# ... or lower than the other foot by this many L (the other foot lifted)
RELATIVE_LIFT_ENTER, RELATIVE_LIFT_EXIT = 0.25, 0.2
# its contacts grow over neighbours slower than this share of the clip's 90th-percentile ankle
# speed (the test starts late at landing and ends early at lift-off) ...
RELATIVE_GROW = 0.3
# ... and gaps of up to this many seconds within them close (noise breaks a stance into pieces)
RELATIVE_GAP_S = 0.1


@dataclass
class FootContact:
    """Result of a clean-up.

    knees, ankles: (F, 2, 3) float64 world metres, left then right; contact: (F, 2) bool;
    floor_z: the planted ankle height used, metres; joints: (F, 16, 3) the cleaned joints
    (None when only legs were given).
    """
    knees: np.ndarray
    ankles: np.ndarray
    contact: np.ndarray
    floor_z: float
    joints: np.ndarray = None


def horizontal_speed(path, fps, *, smooth_frames=1):
    """|d(x, y)/dt| (F,) m/s of a path (F, 3), by central differences (one-sided at the ends)
    of the path averaged over ``smooth_frames`` frames (a centred box, shrunk at the ends)."""
    if path.shape[0] < 2:
        return np.zeros(path.shape[0])
    xy = path[:, :2]
    if smooth_frames > 1:
        kernel = np.ones(smooth_frames)
        counts = np.convolve(np.ones(len(xy)), kernel, mode="same")
        xy = np.stack([np.convolve(xy[:, k], kernel, mode="same") / counts for k in range(2)],
                      axis=1)
    velocity = np.gradient(xy, axis=0) * float(fps)
    return np.linalg.norm(velocity, axis=1)


def contact_runs(flags):
    """[(first, last)] inclusive frame ranges where the (F,) bool ``flags`` are True."""
    padded = np.concatenate([[False], np.asarray(flags, dtype=bool), [False]])
    edges = np.flatnonzero(np.diff(padded.astype(np.int8)))
    return [(int(a), int(b) - 1) for a, b in zip(edges[::2], edges[1::2])]


def _leg_length(hips, knees, ankles):
    lengths = (np.linalg.norm(knees - hips, axis=-1) + np.linalg.norm(ankles - knees, axis=-1))
    leg = float(np.median(lengths))
    if not np.isfinite(leg) or leg <= 0:
        raise VidmocapError("foot contact: the legs have no length (hip, knee and ankle coincide)")
    return leg


def local_floor(ankles, fps, *, window_s, percentile):
    """(F,) the floor under the feet frame by frame: the ``percentile`` of both ankles' heights
    (ankle path (F, 2, 3)) over a centred window of ``window_s`` seconds. A solved clip's
    floor drifts and tilts (its heights wander by tens of centimetres over a walk); the
    planted foot is always the lowest nearby."""
    n_frames = ankles.shape[0]
    half = max(1, int(round(0.5 * window_s * fps)))
    heights = ankles[:, :, 2]
    floor = np.empty(n_frames)
    for f in range(n_frames):
        floor[f] = np.percentile(heights[max(0, f - half):f + half + 1], percentile)
    return floor


def _hysteresis(low_enter, slow_enter, low_exit, slow_exit):
    """(F,) bool: on from a frame both ``*_enter`` flags hold until one ``*_exit`` flag fails."""
    planted = False
    out = np.zeros(len(low_enter), dtype=bool)
    for f in range(len(out)):
        planted = (low_exit[f] and slow_exit[f]) if planted else (low_enter[f] and slow_enter[f])
        out[f] = planted
    return out


def detect_contacts(ankles, fps, *, leg_length):
    """(F, 2) bool: True where the foot (ankle path (F, 2, 3), left and right) is planted.

    Heights h are measured from the floor under the feet (``local_floor``: a solved clip's
    floor drifts by tens of centimetres), speeds v are the smoothed horizontal speeds, L is
    the leg length. Each foot is first tested with absolute thresholds and hysteresis:
        enter when h < HEIGHT_ENTER L and v < SPEED_ENTER L/s, stay while
        h <= HEIGHT_EXIT L and v <= SPEED_EXIT L/s                           (clean motion)
    A foot on which that finds under ``RELATIVE_BELOW_SHARE`` of the clip planted (a noisy
    solve: its planted ankle jitters and drifts at 0.3-1 m/s, so almost nothing passes) is
    decided by the relative test instead, which compares the two feet frame by frame (in a
    walk or a run the planted foot is the slower of the two by far, or the lower by far):
        enter when h < h_r and (v < RELATIVE_SPEED_ENTER v_other
                                or h_other - h > RELATIVE_LIFT_ENTER L),
        stay while h <= h_r' and (v <= RELATIVE_SPEED_EXIT v_other
                                  or h_other - h > RELATIVE_LIFT_EXIT L)
    with h_r, h_r' = RELATIVE_NOISE_ENTER/EXIT sigma_h within [HEIGHT_ENTER/EXIT,
    RELATIVE_HEIGHT_ENTER/EXIT] L, sigma_h the robust spread (1.4826 MAD) of the lower foot's
    height on the frames where it is also the slower by far. Its contacts then have short
    gaps closed and grow towards landing and lift-off (``_grow_relative``). Finally, on both
    kinds, runs shorter than ``MIN_FRAMES`` frames or ``MIN_S`` seconds are dropped and each
    run grows over neighbours that stay low and slow.
    """
    n_frames = ankles.shape[0]
    contact = np.zeros((n_frames, 2), dtype=bool)
    floor = local_floor(ankles, fps, window_s=FLOOR_WINDOW_S, percentile=FLOOR_PERCENTILE)
    heights = ankles[:, :, 2] - floor[:, None]
    smooth = max(1, int(round(SMOOTH_S * fps)))
    speeds = np.stack([horizontal_speed(ankles[:, side], fps, smooth_frames=smooth)
                       for side in range(2)], axis=1)
    h_enter, h_exit = HEIGHT_ENTER * leg_length, HEIGHT_EXIT * leg_length
    v_enter, v_exit = SPEED_ENTER * leg_length, SPEED_EXIT * leg_length
    # the relative test's height limits h_r, h_r' follow the clip's noise sigma_h (measured
    # on stance frames only: the lower foot also the slower by far, not a flight)
    lower_side = heights.argmin(axis=1)
    frames = np.arange(n_frames)
    standing = (speeds[frames, lower_side]
                < RELATIVE_SPEED_ENTER * speeds[frames, 1 - lower_side])
    lower = heights[frames, lower_side][standing] if standing.any() else heights.min(axis=1)
    sigma_h = 1.4826 * float(np.median(np.abs(lower - np.median(lower))))
    hr_enter = float(np.clip(RELATIVE_NOISE_ENTER * sigma_h, h_enter,
                             RELATIVE_HEIGHT_ENTER * leg_length))
    hr_exit = float(np.clip(RELATIVE_NOISE_EXIT * sigma_h, h_exit,
                            RELATIVE_HEIGHT_EXIT * leg_length))
    min_frames = max(MIN_FRAMES, int(round(MIN_S * fps)))
    relative = np.zeros(2, dtype=bool)
    for side in range(2):
        height, speed = heights[:, side], speeds[:, side]
        # (absolute): clean motion
        contact[:, side] = _hysteresis(height < h_enter, speed < v_enter,
                                       height <= h_exit, speed <= v_exit)
        relative[side] = contact[:, side].mean() < RELATIVE_BELOW_SHARE
        if relative[side]:
            # (relative): a noisy solve, on which the absolute test finds (almost) no stance
            other_speed, lift = speeds[:, 1 - side], heights[:, 1 - side] - height
            contact[:, side] = _hysteresis(
                height < hr_enter, (speed < RELATIVE_SPEED_ENTER * other_speed)
                | (lift > RELATIVE_LIFT_ENTER * leg_length),
                height <= hr_exit, (speed <= RELATIVE_SPEED_EXIT * other_speed)
                | (lift > RELATIVE_LIFT_EXIT * leg_length))
    if relative.any():
        _grow_relative(contact, relative, heights, speeds, hr_exit=hr_exit,
                       grow_speed=RELATIVE_GROW * float(np.percentile(speeds, 90.0)),
                       gap_frames=int(round(RELATIVE_GAP_S * fps)))
    for side in range(2):
        height = heights[:, side]
        for first, last in contact_runs(contact[:, side]):
            if last - first + 1 < min_frames:
                contact[first:last + 1, side] = False
        # grow each contact over neighbours that stay low and move little towards it (the
        # smoothed speed lags at the landing and lift-off, where the swing's speed bleeds in)
        step_speed = np.zeros(n_frames)   # |xy(f + 1) - xy(f)| fps
        step_speed[:-1] = np.linalg.norm(np.diff(ankles[:, side, :2], axis=0), axis=1) * fps
        low = height <= h_exit
        slow = SPEED_EXIT * leg_length
        for first, last in contact_runs(contact[:, side]):
            while first > 0 and low[first - 1] and step_speed[first - 1] <= slow \
                    and not contact[first - 1, side]:
                first -= 1
                contact[first, side] = True
            while last < n_frames - 1 and low[last + 1] and step_speed[last] <= slow \
                    and not contact[last + 1, side]:
                last += 1
                contact[last, side] = True
    return contact


def _grow_relative(contact, relative, heights, speeds, *, hr_exit, grow_speed, gap_frames):
    """In place, on the ``relative`` feet of ``contact`` (F, 2): close gaps of up to
    ``gap_frames`` within a foot's contacts (noise breaks one stance into pieces), then grow
    each contact over neighbouring frames where the foot stays below ``hr_exit`` and slower
    than ``grow_speed`` (a fraction of the clip's swing speed) and is not the faster of two
    planted feet (the relative test starts late: at landing the other foot has not yet
    swung fast, and ends early, as the other foot slows to land)."""
    n_frames = contact.shape[0]
    core = contact.copy()
    for side in np.flatnonzero(relative):
        runs = contact_runs(core[:, side])
        for (_, last), (first, _) in zip(runs[:-1], runs[1:]):
            if first - last - 1 <= gap_frames:
                core[last + 1:first, side] = True
    contact[:, relative] = core[:, relative]
    for side in np.flatnonzero(relative):
        other = 1 - side
        free = ((heights[:, side] <= hr_exit) & (speeds[:, side] < grow_speed)
                & ~(core[:, other] & (speeds[:, side] >= speeds[:, other])))
        for first, last in contact_runs(core[:, side]):
            while first > 0 and free[first - 1] and not contact[first - 1, side]:
                first -= 1
                contact[first, side] = True
            while last < n_frames - 1 and free[last + 1] and not contact[last + 1, side]:
                last += 1
                contact[last, side] = True


def reachable_anchor(point, hips, reach, *, iterations=50):
    """A point near ``point`` (3,) that a leg of length ``reach`` reaches from every hip
    position of ``hips`` (N, 3), found by alternating projections onto the balls
    |x - hip| <= reach (the last projection's point when no such point exists)."""
    x = np.asarray(point, dtype=np.float64).copy()
    for _ in range(iterations):
        offsets = x - hips
        distance = np.linalg.norm(offsets, axis=1)
        worst = int(np.argmax(distance))
        if distance[worst] <= reach:
            break
        # project onto the ball of the hip that is furthest away
        x = hips[worst] + offsets[worst] * (reach / distance[worst])
    return x


def _pinned_path(path, contact, floor_z, blend_frames, hips, reach):
    """The ankle path (F, 3) held at one anchor per contact, blended in and out, above floor.

    The anchor is the median of the contact's path, moved to a nearby point the leg
    (``reach`` from the hip path (F, 3)) can hold on every frame of the contact.
    """
    n_frames = path.shape[0]
    weight = np.zeros(n_frames)
    anchor = path.copy()
    for first, last in contact_runs(contact):
        point = np.median(path[first:last + 1], axis=0)
        point[2] = max(point[2], floor_z)
        point = reachable_anchor(point, hips[first:last + 1], reach)
        frames = np.arange(max(0, first - blend_frames), min(n_frames, last + blend_frames + 1))
        # w = 1 inside the contact, falling linearly to 0 over blend_frames on each side
        distance = np.maximum(first - frames, frames - last).clip(min=0)
        w = 1.0 - distance / (blend_frames + 1.0)
        better = w > weight[frames]
        weight[frames[better]] = w[better]
        anchor[frames[better]] = point
    # x' = x + w (anchor - x)
    out = path + weight[:, None] * (anchor - path)
    out[:, 2] = np.maximum(out[:, 2], floor_z)
    return out


def two_bone_ik(hips, knees, ankles, targets):
    """Knees and reachable ankles (each (F, 3)) putting the ankle at ``targets`` by (F1).

    The bend plane and direction are those of the original knee; thigh and shin keep their
    lengths |knee - hip| and |ankle - knee| frame by frame.
    """
    thigh = np.linalg.norm(knees - hips, axis=-1)
    shin = np.linalg.norm(ankles - knees, axis=-1)
    reach = targets - hips
    d = np.linalg.norm(reach, axis=-1)
    u = reach / np.maximum(d, 1e-12)[:, None]
    d = np.clip(d, np.abs(thigh - shin) + 1e-9, thigh + shin - 1e-9)
    # bend direction n: the original knee's offset from the hip-ankle line, made unit
    bend = knees - hips
    bend = bend - np.sum(bend * u, axis=-1, keepdims=True) * u
    norm = np.linalg.norm(bend, axis=-1, keepdims=True)
    fallback = np.cross(u, np.array([1.0, 0.0, 0.0]))
    bend = np.where(norm > 1e-9, bend / np.maximum(norm, 1e-12), fallback)
    # (F1)
    a = (thigh ** 2 - shin ** 2 + d ** 2) / (2.0 * d)
    r = np.sqrt(np.clip(thigh ** 2 - a ** 2, 0.0, None))
    new_knees = hips + a[:, None] * u + r[:, None] * bend
    new_ankles = hips + d[:, None] * u
    return new_knees, new_ankles


def clean_legs(hips, knees, ankles, fps, *, floor_z=None):
    """Pin planted feet. hips, knees, ankles: (F, 2, 3) world metres, left then right.

    Returns FootContact (knees and ankles moved, hips unchanged).
    """
    hips, knees, ankles = (np.asarray(a, dtype=np.float64) for a in (hips, knees, ankles))
    if hips.ndim != 3 or hips.shape[1:] != (2, 3) or knees.shape != hips.shape \
            or ankles.shape != hips.shape:
        raise VidmocapError(f"foot contact: legs must be (frames, 2, 3), not {hips.shape}")
    if not (np.isfinite(hips).all() and np.isfinite(knees).all() and np.isfinite(ankles).all()):
        raise VidmocapError("foot contact: the joint paths contain NaN or infinite values")
    if fps <= 0:
        raise VidmocapError(f"foot contact: fps must be positive, not {fps}")
    leg = _leg_length(hips, knees, ankles)
    if floor_z is None:
        floor_z = float(np.percentile(ankles[:, :, 2], FLOOR_PERCENTILE))
    contact = detect_contacts(ankles, fps, leg_length=leg)
    blend_frames = int(round(BLEND_S * fps))
    new_knees, new_ankles = knees.copy(), ankles.copy()
    for side in range(2):
        # the leg's reach, a hair short of straight so the knee keeps its bend direction
        reach = 0.999 * float(np.min(np.linalg.norm(knees[:, side] - hips[:, side], axis=-1)
                                     + np.linalg.norm(ankles[:, side] - knees[:, side], axis=-1)))
        targets = _pinned_path(ankles[:, side], contact[:, side], floor_z, blend_frames,
                               hips[:, side], reach)
        new_knees[:, side], new_ankles[:, side] = two_bone_ik(
            hips[:, side], knees[:, side], ankles[:, side], targets)
    return FootContact(knees=new_knees, ankles=new_ankles, contact=contact, floor_z=floor_z)


def clean_foot_contact(joints, fps, *, floor_z=None):
    """Pin planted feet of world joints (F, 16, 3), metres, Z up; returns FootContact whose
    ``joints`` is a cleaned copy (only knees and ankles differ)."""
    joints = np.asarray(joints, dtype=np.float64)
    if joints.ndim != 3 or joints.shape[1:] != (16, 3):
        raise VidmocapError(f"foot contact: joints must be (frames, 16, 3), not {joints.shape}")
    idx = np.array([[JOINT_INDEX[name] for name in leg] for leg in _LEGS])  # (2, 3)
    hips, knees, ankles = (joints[:, idx[:, k]] for k in range(3))
    result = clean_legs(hips, knees, ankles, fps, floor_z=floor_z)
    out = joints.copy()
    out[:, idx[:, 1]] = result.knees
    out[:, idx[:, 2]] = result.ankles
    result.joints = out
    return result


def leg_cleaner(fps, *, floor_z=None):
    """A ``legs_cleaner`` for core.retarget.maths.retarget: (hips, knees, ankles) -> (knees, ankles)."""
    def clean(hips, knees, ankles):
        result = clean_legs(hips, knees, ankles, fps, floor_z=floor_z)
        return result.knees, result.ankles
    return clean


def contact_drift(ankles, contact):
    """Horizontal drift of each planted foot: for every contact of either foot, the largest
    distance (m) of the ankle from where it was on the contact's first frame. Returns (N,)."""
    drifts = []
    for side in range(2):
        for first, last in contact_runs(contact[:, side]):
            xy = ankles[first:last + 1, side, :2]
            drifts.append(float(np.max(np.linalg.norm(xy - xy[0], axis=1))))
    return np.array(drifts)


def sliding_speed(ankles, contact, fps):
    """Mean horizontal ankle speed (m/s) between consecutive planted frames of both feet,
    |xy(f + 1) - xy(f)| fps over the f where the foot is planted on f and f + 1 (0 if none)."""
    speeds = []
    for side in range(2):
        both = contact[:-1, side] & contact[1:, side]
        steps = np.linalg.norm(np.diff(ankles[:, side, :2], axis=0), axis=1) * float(fps)
        speeds.append(steps[both])
    speeds = np.concatenate(speeds)
    return float(speeds.mean()) if speeds.size else 0.0
