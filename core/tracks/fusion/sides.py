"""Which of the model's sides is the person's left: chosen on every frame by the tracker.

The model says which side is left, but on faceless or turning figures it reads front as back
and mirrors the body on many frames. Its word is therefore one vote among four, per group of
landmarks (the upper body: face, shoulders, arms; the lower body: hips, legs):
- continuity: how far the group's joints would lie from the tracker's prediction or the last
  frame (in torso lengths, squared and capped so one wild joint cannot decide; the shoulders and
  hips, which move least, weigh most);
- appearance, where continuity leaves the choice close: the morph-block difference D of the
  group's limb blocks, placed on the joints, against their frame-one colour models (each side's
  own templates), relative to its typical D;
- the model's own continuity: how far the group's joints would lie from the previous frame's
  landmark cue (the model's answer there, under the labelling chosen there). The prediction
  carries the tracker's own errors: after a few frames of poor answers it can sit nearer the
  mirrored labelling than the true one, and a choice made on it alone then swaps the sides for
  good while the model's answers run on smoothly. The model's last answer carries none of them;
- the model's own labelling, a small preference that only breaks ties, growing where the
  model has kept saying the opposite of the tracker for many frames (``overrule_cost``).
On a keyframe the artist's keyed joints vote too, far above the rest: a key on one joint of a
group settles the labelling of the whole group there.
"""

import numpy as np

from ..landmarks import LANDMARK_NAMES, MIRROR
from ...body import JOINT_INDEX

_UPPER = [i for i, n in enumerate(LANDMARK_NAMES)
          if not any(k in n for k in ("hip", "knee", "ankle", "heel", "foot"))]
_LOWER = [i for i, n in enumerate(LANDMARK_NAMES)
          if any(k in n for k in ("hip", "knee", "ankle", "heel", "foot"))]
# landmark index groups, and our joints each group decides
GROUPS = (
    (np.array(_UPPER), [JOINT_INDEX[n] for n in ("shoulder_l", "elbow_l", "wrist_l",
                                                  "shoulder_r", "elbow_r", "wrist_r")]),
    (np.array(_LOWER), [JOINT_INDEX[n] for n in ("hip_l", "knee_l", "ankle_l",
                                                  "hip_r", "knee_r", "ankle_r")]),
)
CONTINUITY_CAP = 1.0       # torso lengths: beyond this a joint counts as this far
CONTINUITY_SCALE = 0.25    # torso lengths: the distance that costs 1
APPEARANCE_WEIGHT = 0.5    # cost per unit of relative D
MODEL_PREFERENCE = 0.05    # cost of overruling the model's own labelling
PERSISTENT_PREFERENCE = 30.0 # and its growth when the model persists (``overrule_cost``)
PERSISTENT_FROM = 0.75
OVERRULED_RATE = 1.0 / 15.0  # the running share's update rate per frame


def permutation(flips):
    """The landmark index permutation (39,) int for per-group swaps ``flips`` (n_groups,) bool:
    landmarks[permutation(flips)] relabels the model's answer."""
    perm = np.arange(len(MIRROR))
    for (idx, _joints), flip in zip(GROUPS, flips):
        if flip:
            perm[idx] = MIRROR[idx]
    return perm


# continuity weight of each group joint (the groups' order: root, middle, end joint per side):
# the shoulders and hips move least and decide most
CONTINUITY_WEIGHTS = np.array([3.0, 1.5, 1.0, 3.0, 1.5, 1.0])
# appearance is looked at only where continuity leaves the choice this close (cost units)
AMBIGUOUS = 4.0
# a keyed joint's continuity weight (to its key), against CONTINUITY_WEIGHTS' 1-3
KEY_WEIGHT = 20.0
# the weight of the continuity to the model's previous answer, against the continuity to the
# tracker's prediction (1)
MODEL_CONTINUITY_WEIGHT = 0.5


def continuity_cost(joints, pred, torso, prev=None, weights=None):
    """Sum over joints of min(|x - ref| / torso, cap)^2 / scale^2; joints, pred (K, 2); ref the
    nearer of the prediction and, when given, the previous frame's joints prev (K, 2) (a
    prediction that overshoots cannot then swap the sides)."""
    d = np.hypot(*(joints - pred).T)
    if prev is not None:
        d = np.minimum(d, np.hypot(*(joints - prev).T))
    d = np.minimum(d / max(torso, 1e-6), CONTINUITY_CAP)
    w = np.ones(len(d)) if weights is None else weights
    return float(np.sum(w * (d / CONTINUITY_SCALE) ** 2))


def overrule_cost(overruled):
    """Extra cost (n_groups,) of overruling the model's labelling, from each group's running
    share of recent frames on which it was overruled (``overruled`` (n_groups,) in [0, 1]):
    MODEL_PREFERENCE, growing by up to PERSISTENT_PREFERENCE as that share rises from
    PERSISTENT_FROM to 1. A model that mirrors at random is overruled on about half the frames
    and gains nothing; one that keeps saying the opposite of the tracker for many frames (the
    tracker swapped the legs when they crossed) wins back the next close choice."""
    share = np.clip((np.asarray(overruled, np.float64) - PERSISTENT_FROM)
                    / (1.0 - PERSISTENT_FROM), 0.0, 1.0)
    return MODEL_PREFERENCE + PERSISTENT_PREFERENCE * share


def key_cost(joints, keys, group, torso):
    """KEY_WEIGHT x the continuity cost of a group's keyed joints to their keys: joints (16, 2);
    keys {joint index: (2,)} px; group: the group's joint indices. 0 when none is keyed."""
    keyed = [j for j in group if j in keys]
    if not keyed:
        return 0.0
    target = np.array([keys[j] for j in keyed], np.float64)
    return KEY_WEIGHT * continuity_cost(joints[keyed], target, torso)


def choose_flips(candidates, pred, torso, appearance=None, prev=None, overruled=None,
                 keys=None, prev_cue=None):
    """Pick each group's labelling.

    candidates: {flips tuple: (16, 2) joints under that labelling}, at least the labellings
    that swap one group alone and none (each group's flip is chosen on its own joints);
    pred: (16, 2) the prediction; torso: px; appearance: None or callable(joints (16, 2),
    group joints list) -> relative D (float, 1 = typical); prev: None or (16, 2) the previous
    frame's joints (``continuity_cost``); overruled: None or (n_groups,) the running share of
    frames each group's labelling overruled the model (``overrule_cost``); keys: None or
    {joint index: (2,) px} the artist's keyed joints on this frame (``key_cost``); prev_cue:
    None or (16, 2) the previous frame's landmark cue (NaN where it had none; a group with a
    NaN joint there gets no such vote).
    Returns (flips tuple of bool, costs (n_groups, 2)).
    """
    costs = np.zeros((len(GROUPS), 2))
    extra = overrule_cost(np.zeros(len(GROUPS)) if overruled is None else overruled)
    for g, (_idx, group) in enumerate(GROUPS):
        for flip in (False, True):
            key = tuple(flip if k == g else False for k in range(len(GROUPS)))
            joints = candidates[key]
            cost = continuity_cost(joints[group], pred[group], torso,
                                   None if prev is None else prev[group], CONTINUITY_WEIGHTS)
            if prev_cue is not None and np.all(np.isfinite(prev_cue[group])):
                cost += MODEL_CONTINUITY_WEIGHT * continuity_cost(
                    joints[group], prev_cue[group], torso, None, CONTINUITY_WEIGHTS)
            if flip:
                cost += extra[g]
            if keys:
                cost += key_cost(joints, keys, group, torso)
            costs[g, int(flip)] = cost
        if appearance is not None and abs(costs[g, 1] - costs[g, 0]) < AMBIGUOUS:
            for flip in (False, True):
                key = tuple(flip if k == g else False for k in range(len(GROUPS)))
                costs[g, int(flip)] += APPEARANCE_WEIGHT * appearance(candidates[key], group)
    return tuple(bool(c[1] < c[0]) for c in costs), costs
