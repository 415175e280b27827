"""Which of the model's sides is the person's left: a chain over the frames and the side groups.

The model says which side is left, but on faceless or turning figures it reads front as back
and mirrors the body on many frames, and its answers are poor on some frames. Its word is
therefore weighed against continuity, for each group of landmarks (the upper body: face,
shoulders, arms; the lower body: hips, legs), by a chain (``SideChain``) over the frames whose
answers were taken. Its state on a frame says, group by group, whether the model's labelling
there is swapped. A path of states costs:
- continuity: how far each labelled joint moved from the last answer's joints under the
  previous state (torso lengths, squared and capped so one wild joint cannot decide; the
  shoulders and hips, which move least, weigh most). It is measured between the model's
  answers, never against the tracker's prediction, which carries the tracker's own errors:
  after a few poor answers a prediction can sit nearer the mirrored labelling than the true
  one, and a choice made on it swaps the sides for good;
- the model's word: CHAIN_PREFERENCE for every group and frame that overrules it, and SPLIT
  more for a frame that overrules it for one group and not the other: the model's own mirror
  is of the whole body, so a group swapped alone is the likelier mistake;
- the artist's keys: each keyed joint's distance to its key, at KEY_WEIGHT times a joint's
  continuity. A key on a whole limb settles its group's labelling on its frame; a single key
  is a strong vote but not the last word (the model may have confused that one joint alone,
  the wrists as the hands cross, where swapping the whole group would be wrong);
- appearance, where the rest leaves the choice close: the morph-block difference D of the
  group's limb blocks, placed on the joints, against their frame-one colour models (each
  side's own templates), relative to its typical D.
The best path is kept by dynamic programming (Viterbi). A swap that continuity barely chose
(limbs crossing) costs no more than the answers around it, so the model's word, frame after
frame, wins it back: the best path then swaps back on the frame of the close call, and the
frames since (up to CHAIN_WINDOW) are relabelled. A mirror the model makes at once (its answer
jumps to the other side) is a large continuity cost, and holds.
"""

from collections import deque
from dataclasses import dataclass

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


def side_pairs(g):
    """The (left, right) joint index pairs of side group g (its joints: left root, middle,
    end, then the right ones)."""
    joints = GROUPS[g][1]
    half = len(joints) // 2
    return list(zip(joints[:half], joints[half:]))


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
# appearance is looked at only where the rest leaves the choice this close (cost units)
AMBIGUOUS = 4.0
# a keyed joint's continuity weight (to its key), against CONTINUITY_WEIGHTS' 1-3
KEY_WEIGHT = 5.0


def continuity_cost(joints, ref, torso, weights=None):
    """Sum over joints of w min(|x - ref| / torso, cap)^2 / scale^2; joints, ref (K, 2) px;
    torso px; weights (K,) (default 1)."""
    d = np.hypot(*(joints - ref).T)
    d = np.minimum(d / max(torso, 1e-6), CONTINUITY_CAP)
    w = np.ones(len(d)) if weights is None else weights
    return float(np.sum(w * (d / CONTINUITY_SCALE) ** 2))


def key_cost(joints, keys, group, torso):
    """KEY_WEIGHT x the continuity cost of a group's keyed joints to their keys: joints (16, 2);
    keys {joint index: (2,)} px; group: the group's joint indices. 0 when none is keyed."""
    keyed = [j for j in group if j in keys]
    if not keyed:
        return 0.0
    target = np.array([keys[j] for j in keyed], np.float64)
    return KEY_WEIGHT * continuity_cost(joints[keyed], target, torso)


# -- the labelling as a chain over the model's answers ------------------------------------------

# the cost of a labelling that overrules the model's own, per frame
CHAIN_PREFERENCE = 0.5
# how many frames back a choice can still be revised (frames kept per group)
CHAIN_WINDOW = 60


def single_flip(g, flip):
    """The candidates key that flips group g alone (or none)."""
    return tuple(flip if k == g else False for k in range(len(GROUPS)))


# the groups' labellings taken together: state k swaps group g where bit g of k is set
STATES = np.array([[(k >> g) & 1 for g in range(len(GROUPS))] for k in range(2 ** len(GROUPS))])
# the cost of a state that overrules the model for some groups and not for others, per frame:
# the model's own mirror is of the whole body (front read as back), while a group swapped alone
# was more often the chain's own mistake
SPLIT = 1.0


@dataclass
class _Entry:
    row: int            # the frame's row in the run
    chosen: int         # the state (``STATES``) kept for the frame
    back: np.ndarray    # (n_states,) int: each state's best predecessor
    keyed: bool = False  # a keyframe: the artist's word, never relabelled, nor what lies before


class SideChain:
    """The side groups' labellings as one chain over the frames whose answers were taken
    (module docstring), its states the groups' labellings together (``STATES``), solved
    forwards by dynamic programming:

        V_t(s) = min_p [V_(t-1)(p) + sum_g continuity_g(x_t(s_g), x_(t-1)(p_g))] + u_t(s)

    x_t(s_g): group g's joints under its labelling s_g on frame t; u_t(s): CHAIN_PREFERENCE per
    group that s overrules the model for, SPLIT where it overrules some groups and not all, the
    keys and appearance per group. Each frame keeps every state's best predecessor for
    CHAIN_WINDOW frames, so a best path that changed its mind names the frames to relabel.

    candidates: {flips tuple: (16, 2) px} our joints under each labelling on frame one;
    markers (16, 2) px: the frame-one joints; torso px.
    """

    def __init__(self, candidates, markers, torso):
        group_cost = np.zeros((len(GROUPS), 2))
        self.last = [[None, None] for _ in GROUPS]
        for g, (_idx, group) in enumerate(GROUPS):
            for s in (0, 1):
                joints = candidates[single_flip(g, bool(s))][group]
                group_cost[g, s] = continuity_cost(joints, markers[group], torso,
                                                   CONTINUITY_WEIGHTS)
                self.last[g][s] = joints.copy()
        self.cost = np.array([sum(group_cost[g, state[g]] for g in range(len(GROUPS)))
                              for state in STATES])
        self.cost -= self.cost.min()
        self.chosen = int(np.argmin(self.cost))
        self.history = deque([_Entry(0, self.chosen, np.zeros(len(STATES), int))],
                             maxlen=CHAIN_WINDOW)

    def flips(self):
        """The labelling kept on the last frame: (n_groups,) tuple of bool."""
        return tuple(bool(b) for b in STATES[self.chosen])

    def propose(self, candidates, torso, keys=None, appearance=None):
        """The labelling of a new answer: (flips tuple, the proposal for ``swaps`` and
        ``commit``: (costs (n_states,), best predecessors (n_states,), the chosen state,
        candidates)). candidates: {flips tuple: (16, 2) px} our joints under each labelling;
        torso px; keys: None or {joint index: (2,) px} the frame's keyed joints; appearance:
        None or callable(joints (16, 2), group joints) -> relative D (1 = typical)."""
        n = len(GROUPS)
        cont = np.zeros((n, 2, 2))   # cont[g, s, p]: group g's continuity from p to s
        unary = np.zeros((n, 2))     # unary[g, s]: the model's word and the keys
        for g, (_idx, group) in enumerate(GROUPS):
            for s in (0, 1):
                joints = candidates[single_flip(g, bool(s))]
                for p in (0, 1):
                    cont[g, s, p] = continuity_cost(joints[group], self.last[g][p], torso,
                                                    CONTINUITY_WEIGHTS)
                unary[g, s] = CHAIN_PREFERENCE if s else 0.0
                if keys:
                    unary[g, s] += key_cost(joints, keys, group, torso)
            if appearance is not None:
                # the group's choice as if alone (its best past under each labelling) is close
                past = [self.cost[STATES[:, g] == p].min() for p in (0, 1)]
                alone = [min(past[p] + cont[g, s, p] for p in (0, 1)) + unary[g, s]
                         for s in (0, 1)]
                if abs(alone[1] - alone[0]) < AMBIGUOUS:
                    for s in (0, 1):
                        unary[g, s] += APPEARANCE_WEIGHT * appearance(
                            candidates[single_flip(g, bool(s))], group)
        new = np.zeros(len(STATES))
        back = np.zeros(len(STATES), int)
        for k, state in enumerate(STATES):
            # V_t(s) = min_p [V_(t-1)(p) + sum_g continuity_g] + u_t(s)
            via = [self.cost[q] + sum(cont[g, state[g], STATES[q, g]] for g in range(n))
                   for q in range(len(STATES))]
            back[k] = int(np.argmin(via))
            new[k] = (min(via) + sum(unary[g, state[g]] for g in range(n))
                      + (SPLIT if 0 < state.sum() < n else 0.0))
        chosen = int(np.argmin(new))
        return tuple(bool(b) for b in STATES[chosen]), (new, back, chosen, candidates)

    def swaps(self, proposal):
        """(n_groups,) bool: groups whose best path says the last frame kept the wrong
        labelling (the track there is mirrored)."""
        _new, back, chosen, _c = proposal
        return STATES[back[chosen]] != STATES[self.chosen]

    def commit(self, proposal, row, keys=None):
        """Take the proposal for the frame at ``row`` (keys: the frame's keyed joints
        {joint index: (2,) px}, which the next frame's continuity is measured from, in place
        of the answer); returns [(first row, last row, group)] of earlier frames to relabel
        (their kept labelling was not the best path's; never a keyframe nor a frame before
        one)."""
        new, back, chosen, candidates = proposal
        relabel = []
        state = back[chosen]
        entries = list(self.history)
        for k in range(len(entries) - 1, 0, -1):
            entry = entries[k]
            if entry.chosen == state or entry.keyed:
                break
            for g in np.flatnonzero(STATES[entry.chosen] != STATES[state]):
                relabel.append((entries[k - 1].row + 1, entry.row, int(g)))
            entry.chosen = state
            state = entry.back[state]
        self.cost = new - new.min()
        for g, (_idx, group) in enumerate(GROUPS):
            for s in (0, 1):
                self.last[g][s] = candidates[single_flip(g, bool(s))][group].copy()
                for k, j in enumerate(group):
                    if keys and j in keys:
                        self.last[g][s][k] = keys[j]
        self.chosen = chosen
        self.history.append(_Entry(row, chosen, back, bool(keys)))
        return relabel
