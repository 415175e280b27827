"""The fused tracker's steps, each a function of a small per-frame state (``FrameState``) and
the body's lasting state (``Body``), so each can be tested alone.

    predict        Kalman prediction of every joint (equations 1-2)
    crop_for       the model's crop from the prediction: turned to the body's axis, scaled
    landmark_candidates  our joints from the model's landmarks, under each labelling
    measure_stage  morph-block matches of one stage's parts (equations 3-5)
    fuse_joint     landmark and block cue weighted by their reliabilities, gated
    check_bone     the bones keep their lengths within foreshortening
    update         Kalman update, colour-model adaptation, body scale
    halfway        the model's answer on a frame it skipped, from the frames either side
    marker_fit     how far an answer on frame one lies from the artist's markers
"""

from dataclasses import dataclass, field

import numpy as np

from ..landmarks import LIMB_LANDMARK, joints_from_landmarks
from ..landmarks.blazepose import Crop
from ..landmarks.joints import HEAD, HIPS, SHOULDERS
from ..morph_block import sample_block
from ..sibling_search import AnchoredSearch, search_anchored_blocks
from ...body import JOINT_INDEX, JOINTS
from ..plan import PARTS
from . import sides
from .definitions import JointDefinitions

HEAD_TOP, NECK, CHEST, PELVIS = (JOINT_INDEX[n] for n in ("head_top", "neck", "chest", "pelvis"))
N = len(JOINTS)
# the tip joint of each part -> its anchor joint (head_top is the root; chest hangs from the trunk)
ANCHOR = {JOINT_INDEX[p.tip]: JOINT_INDEX[p.anchor] for p in PARTS}
# fusion order: head_top, then the parts stage by stage (head -> trunk -> limbs), chest with
# the pelvis
FUSE_STAGES = ((HEAD_TOP,), (NECK,), (PELVIS, CHEST),
               tuple(JOINT_INDEX[n] for n in ("shoulder_l", "shoulder_r", "hip_l", "hip_r")),
               tuple(JOINT_INDEX[n] for n in ("elbow_l", "elbow_r", "knee_l", "knee_r")),
               tuple(JOINT_INDEX[n] for n in ("wrist_l", "wrist_r", "ankle_l", "ankle_r")))

# crop: half its side is the body's reach from the hips (turned frame) plus a hand's or foot's
# length (CROP_PAD torso lengths), times CROP_MARGIN
CROP_MARGIN = 1.2
CROP_PAD = 0.35
# a frame's crop side stays within this factor of the last good crop's; while the person is
# lost, the crop grows by REFIND_GROWTH per frame around where it was last held
CROP_CHANGE = 1.3
REFIND_GROWTH = 0.25
REFIND_MAX_LOST = 4
# the crop turns at most CROP_TURN radians a frame, over at most TURN_FRAMES frames (a frame the
# model skipped or whose answer was refused), from the last crop whose landmarks were taken: a
# body turns in the image plane by a few tenths of a radian a frame at most (a cartwheel at a
# turn a second: 0.2), while a filter overshooting a jerk can whip the predicted trunk round by
# a right angle, and the model misreads a body turned that far in its crop
CROP_TURN = 0.35
TURN_FRAMES = 2
# a block match further than GATE torso lengths (plus the joint's motion) from the prediction
# keeps OUT_OF_GATE of its weight
GATE = 0.6
OUT_OF_GATE = 0.02
# the landmark cue's weight against the block cue's (each times its reliability)
LANDMARK_WEIGHT = 1.0
BLOCK_WEIGHT = 0.3
# the model's answer as a whole is refused when its joints' median distance from the
# prediction exceeds this (torso lengths): another person, or the model lost the body
BODY_GATE = 0.8
# a bone may grow to this times its longest known length (frame one, anatomical) x body scale
BONE_SLACK = 1.2
# block search: radius and ring step as fractions of the part's length
SEARCH_RATIO = 0.3
STEP_RATIO = 0.1


@dataclass
class FrameState:
    """What one frame's steps pass on (pixels of the full frame; (16, ...) rows in JOINTS order).

    number: frame number; pred: (16, 2) the Kalman prediction; landmarks: Landmarks or None
    (relabelled to the person's sides); cue_l, rel_l: (16, 2) landmark cue (NaN where none) and
    its reliability (16,) in [0, 1]; cue_b, rel_b: the same for the block matches, d_b (16,)
    their D; xy, conf: (16, 2) the fused joints and (16,) their confidence; keyed: (16,) bool.
    """
    number: int
    pred: np.ndarray
    landmarks: object = None
    cue_l: np.ndarray = field(default_factory=lambda: np.full((N, 2), np.nan))
    rel_l: np.ndarray = field(default_factory=lambda: np.zeros(N))
    cue_b: np.ndarray = field(default_factory=lambda: np.full((N, 2), np.nan))
    rel_b: np.ndarray = field(default_factory=lambda: np.zeros(N))
    d_b: np.ndarray = field(default_factory=lambda: np.full(N, np.nan))
    xy: np.ndarray = field(default_factory=lambda: np.full((N, 2), np.nan))
    conf: np.ndarray = field(default_factory=lambda: np.zeros(N))
    keyed: np.ndarray = field(default_factory=lambda: np.zeros(N, bool))


@dataclass
class Reading:
    """The model's answer on one frame, as the fusion takes it: presence (float, recorded
    whether or not the answer was taken); where taken: landmarks (Landmarks relabelled to the
    person's sides, None on a frame the model skipped), cue_l (16, 2) px, rel_l (16,), xyz
    (16, 3) m; refound: the person was found again on this frame after being lost; hidden:
    the person is hidden behind someone else (an answer was refused for its look), so the joints
    coast."""
    presence: float
    landmarks: object = None
    cue_l: np.ndarray = None
    rel_l: np.ndarray = None
    xyz: np.ndarray = None
    refound: bool = False
    hidden: bool = False


def halfway(prev, presence, xyz, after):
    """The Reading of a frame the model skipped, between the last fused frame (its state prev,
    its presence float and model 3D xyz (16, 3)) and the next frame's Reading ``after``: the
    landmark cue and the model's 3D halfway between the two answers, the reliability and
    presence the lower of the two; no landmark cue unless both answers were taken."""
    reading = Reading(presence=min(presence, after.presence))
    if prev.landmarks is None or after.landmarks is None:
        return reading
    # x_s = (x_(s-1) + x_(s+1)) / 2: the motion over the two frames taken as uniform
    reading.cue_l = 0.5 * (prev.cue_l + after.cue_l)
    reading.rel_l = np.minimum(prev.rel_l, after.rel_l)
    reading.xyz = 0.5 * (xyz + after.xyz)
    return reading


def torso_of(xy):
    """Neck-to-pelvis length of joints xy (16, 2), px (at least 1)."""
    return max(float(np.hypot(*(xy[NECK] - xy[PELVIS]))), 1.0)


# -- predict ------------------------------------------------------------------------------------

def predict(kalmans):
    """Equation 1 for every joint: (16, 2) predicted positions."""
    return np.array([k.predict() for k in kalmans])


# -- crop and run the model ---------------------------------------------------------------------

def crop_for(xy, *, margin=CROP_MARGIN, theta=None):
    """The model's crop around the body at joints xy (16, 2): centred on the pelvis, turned so
    the neck is straight above it (or by ``theta``), its half side the furthest joint's reach
    from the pelvis along either crop axis plus CROP_PAD torso lengths, times ``margin``."""
    up = xy[NECK] - xy[PELVIS]
    if theta is None:
        # up = (sin theta, -cos theta)
        theta = float(np.arctan2(up[0], -up[1]))
    u = np.array([np.cos(theta), np.sin(theta)])
    v = np.array([-np.sin(theta), np.cos(theta)])
    d = xy - xy[PELVIS]
    reach = float(max(np.abs(d @ u).max(), np.abs(d @ v).max()))
    half = (reach + CROP_PAD * torso_of(xy)) * margin
    return Crop((float(xy[PELVIS, 0]), float(xy[PELVIS, 1])), max(2.0 * half, 16.0), theta)


def crop_near(pred, good, held, lost, frames=1):
    """The crop of a frame: ``crop_for`` the prediction pred (16, 2), its side kept within
    CROP_CHANGE and its turn within CROP_TURN a frame (over ``frames`` frames since, at most
    TURN_FRAMES) of the last crop whose landmarks were taken (``good``: a wild prediction must
    not blow the crop up nor spin it round). After ``lost`` frames without landmarks the person
    is looked for where it was last held (held (16, 2)): the last good crop's turn and side,
    grown by REFIND_GROWTH per lost frame (up to REFIND_MAX_LOST frames)."""
    if lost > 0:
        grow = 1.0 + REFIND_GROWTH * min(lost, REFIND_MAX_LOST)
        return Crop((float(held[PELVIS, 0]), float(held[PELVIS, 1])), good.side * grow,
                    good.theta)
    crop = crop_for(pred)
    side = float(np.clip(crop.side, good.side / CROP_CHANGE, good.side * CROP_CHANGE))
    turn = (crop.theta - good.theta + np.pi) % (2.0 * np.pi) - np.pi
    # over the frame or two between the model's reads; a lost body's prediction is no surer
    limit = CROP_TURN * min(max(frames, 1), TURN_FRAMES)
    theta = good.theta + float(np.clip(turn, -limit, limit))
    return Crop(crop.centre, side, theta)


def landmark_reliability(lm):
    """(16,) in [0, 1]: the pose presence times each joint's landmark visibility (limb joints:
    their own landmark; the others: the mean over the head's, shoulders' and hips' landmarks),
    visibility counted from 0.3 (an unseen landmark is still roughly in place)."""
    vis = np.empty(N)
    trunk = lm.visibility[list(SHOULDERS) + list(HIPS)].mean()
    vis[:] = trunk
    vis[HEAD_TOP] = lm.visibility[list(HEAD)].mean()
    vis[NECK] = 0.5 * (vis[HEAD_TOP] + trunk)
    for name, k in LIMB_LANDMARK.items():
        vis[JOINT_INDEX[name]] = lm.visibility[k]
    return lm.pose_presence * (0.3 + 0.7 * vis)


def relabel(lm, perm):
    """The Landmarks with their indices permuted (the person's own sides)."""
    from dataclasses import replace
    return replace(lm, xy=lm.xy[perm], z=lm.z[perm], visibility=lm.visibility[perm],
                   presence=lm.presence[perm], world=lm.world[perm])


def landmark_candidates(lm, definitions, correction=None):
    """Our joints (16, 2) px under each of the four labellings of the model's answer lm
    ({flips tuple: joints}), through the learned definitions, plus ``correction`` (16, 2)
    where given."""
    candidates = {}
    for flips in ((False, False), (True, False), (False, True), (True, True)):
        candidates[flips] = definitions.apply(lm.xy[sides.permutation(flips)])
        if correction is not None:
            candidates[flips] = candidates[flips] + correction
    return candidates


def marker_fit(lm, markers):
    """How far the model's answer lm lies from the artist's markers (16, 2) px: over the side
    groups, the mean distance of the group's joints (under the definitions of landmarks alone,
    ``JointDefinitions()``) to the markers under the nearer of its two labellings, summed, in
    torso lengths of the markers."""
    candidates = landmark_candidates(lm, JointDefinitions())
    fit = 0.0
    for g, (_idx, group) in enumerate(sides.GROUPS):
        fit += min(float(np.mean(np.hypot(*(candidates[flips][group] - markers[group]).T)))
                   for flips in (sides.single_flip(g, False), sides.single_flip(g, True)))
    return fit / torso_of(markers)


def model_xyz(lm):
    """Our 16 joints' 3D (16, 3) metres from the (relabelled) world landmarks, hips-centred."""
    xyz = joints_from_landmarks(lm.world)
    return xyz - lm.world[list(HIPS)].mean(axis=0)


# -- measure with the blocks --------------------------------------------------------------------

def measure_stage(parts, work, offset, xy, starts, joints, scale):
    """Morph-block matches of the parts whose tips are ``joints`` (a stage), anchored at their
    already fused anchors xy (16, 2); each search starts at starts[j] (16, 2).

    parts: {tip joint: PartModel}; work, offset: the working image (h, w, 3) float32 and its
    top-left corner in the frame; scale: the body's image scale against frame one.
    Returns {joint: (tip (2,) frame px, D)}.
    """
    searches, order = [], []
    for j in joints:
        part = parts.get(j)
        if part is None or not np.all(np.isfinite(xy[ANCHOR[j]])):
            continue
        length = part.length * scale
        step = max(1.0, STEP_RATIO * length)
        walk = dict(step=step, max_rings=max(1, int(np.ceil(SEARCH_RATIO * length / step))),
                    min_rings=1, final_step=max(0.5, step / 4), refine_rings=1)
        width = None if part.follows_length else part.width * scale
        searches.append(AnchoredSearch(part.model, anchor=xy[ANCHOR[j]] - offset,
                                       tip=starts[j] - offset, width=width,
                                       width_per_length=part.width_ratio
                                       if part.follows_length else None, walk=walk))
        order.append(j)
    out = {}
    if searches:
        for j, result in zip(order, search_anchored_blocks(work, searches)):
            out[j] = (np.asarray(result.point, np.float64) + offset, float(result.cost))
    return out


# -- fuse ---------------------------------------------------------------------------------------

def fuse_joint(pred, cue_l, rel_l, cue_b, rel_b, torso, motion=0.0):
    """One joint's fused position and confidence.

    pred, cue_l, cue_b: (2,) px (a cue NaN where absent); rel_l, rel_b: reliabilities in
    [0, 1]; torso: px; motion: the joint's predicted motion this frame, px (widens the gate).
    Each cue is weighted by its reliability (landmark x LANDMARK_WEIGHT, block x BLOCK_WEIGHT).
    The landmark is the one cue that owes nothing to the track's past: it counts wherever it
    lies (an answer lying elsewhere as a whole was already refused by the body gate). The block
    match searches from the prediction, so it carries the track's own errors: one further than
    the gate (GATE torso lengths + motion) from the prediction keeps only OUT_OF_GATE of its
    weight, and alone (no landmark) it gives way to the prediction, with low confidence.
    Returns (xy (2,), confidence in [0, 1]).
    """
    gate = GATE * torso + motion
    cues, weights, rels = [], [], []
    has_l = np.all(np.isfinite(cue_l)) and rel_l * LANDMARK_WEIGHT > 0
    if has_l:
        cues.append(cue_l)
        weights.append(LANDMARK_WEIGHT * rel_l)
        rels.append(rel_l)
    if np.all(np.isfinite(cue_b)) and rel_b * BLOCK_WEIGHT > 0:
        inside = float(np.hypot(*(cue_b - pred))) <= gate
        if not inside and not has_l:
            return pred.copy(), 0.1
        cues.append(cue_b)
        weights.append(BLOCK_WEIGHT * rel_b * (1.0 if inside else OUT_OF_GATE))
        rels.append(rel_b if inside else 0.0)
    if not cues:
        return pred.copy(), 0.0
    w = np.array(weights)
    # x = sum_k w_k c_k / sum_k w_k
    xy = (w[:, None] * np.array(cues)).sum(axis=0) / w.sum()
    # confidence: the most reliable cue that counts
    return xy, float(np.clip(max(rels), 0.0, 1.0))


# -- check the skeleton -------------------------------------------------------------------------

def check_bone(xy, j, longest, scale):
    """Shorten the bone from ANCHOR[j] to j of xy (16, 2) (in place) to at most BONE_SLACK x
    its longest known length ``longest`` (px on frame one) x scale; True where it was cut."""
    a = ANCHOR.get(j)
    if a is None:
        return False
    d = xy[j] - xy[a]
    length = float(np.hypot(*d))
    cap = BONE_SLACK * longest * scale
    if length <= cap or length < 1e-9:
        return False
    xy[j] = xy[a] + d * (cap / length)
    return True


def body_scale(xy, longest):
    """The body's image scale against frame one from joints xy (16, 2): the upper quartile
    over the bones of length / longest (foreshortening only shortens a bone)."""
    ratios = [np.hypot(*(xy[j] - xy[a])) / longest[j] for j, a in ANCHOR.items()
              if longest[j] > 0]
    return float(np.percentile(ratios, 75))


# -- update -------------------------------------------------------------------------------------

def update(kalmans, state, r0):
    """Equation 2 for every joint with the fused position; the measurement noise grows as the
    confidence falls (r0 / confidence), and a joint without a trustworthy cue (below 0.3) has
    its velocity and acceleration halved; a keyed joint restarts its filter there."""
    for j, k in enumerate(kalmans):
        if state.keyed[j]:
            k.reset(state.xy[j])
        else:
            k.update(state.xy[j], r=r0 / max(state.conf[j], 0.05))
            if state.conf[j] < 0.3:
                # no trustworthy cue: stop extrapolating (a lost joint must not fly off)
                k.x[2:] *= 0.5


def adapt_blocks(parts, work, offset, state, rate, min_conf=0.6):
    """The colour model of every part whose tip and anchor were fused confidently adapts to the
    block at the fused joints (linear weighting)."""
    for j, part in parts.items():
        a = ANCHOR[j]
        if min(state.conf[j], state.conf[a]) < min_conf and not state.keyed[j]:
            continue
        d = state.xy[j] - state.xy[a]
        length = max(float(np.hypot(*d)), 1e-3)
        theta = float(np.arctan2(d[1], d[0]))
        width = part.width_ratio * length if part.follows_length else part.width
        sample = sample_block(work, state.xy[a] - offset, theta, length, width, part.model.shape)
        if state.keyed[j]:
            part.model.reset_adapted(sample)
        else:
            part.model.adapt(sample, rate)
