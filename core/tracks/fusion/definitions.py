"""Our joints from the model's landmarks: each joint's relation, learned from the artist's markers.

The model's landmarks are not our joints (our neck is the top of the neck; head_top, chest and
pelvis have no landmark; mocap hips sit elsewhere than the model's). Each joint j is written in
a small frame built from the landmarks, which turns and scales with the body:

    x_j = A_j(lm) + a_j E1_j(lm) + b_j E2_j(lm)

A_j is a landmark point (a landmark, or a mean of landmarks), E1_j and E2_j two vectors between
landmarks (the torso, the shoulder or hip line, a bone, or a vector turned a quarter, perp). The
coefficients (a_j, b_j) are learned from a frame where both the markers and the landmarks are
known (frame one, every keyframe) by ridge-regularised least squares:

    c = (M^T M + lambda s^2 I)^-1 M^T (m - A),   M = [E1 E2] (2 x 2),  s = the torso length

so a joint whose frame is degenerate on that frame (the shoulder line seen end-on) keeps a small
offset instead of a huge one. Limb joints (elbows, wrists, knees, ankles) sit at their landmark
plus an offset in their bone's frame, capped at LIMB_OFFSET_CAP of the bone; a limb marker
further than LIMB_MISREAD torso lengths from its landmark learns no offset at all (on that frame
the model misread the limb, and an offset learned from it would be carried into every frame).
"""

import numpy as np

from ..landmarks import LIMB_LANDMARK
from ..landmarks.joints import HEAD, HIPS, SHOULDERS
from ...body import JOINT_INDEX, JOINTS

RIDGE = 0.02
LIMB_OFFSET_CAP = 0.3
# a limb joint further than LIMB_MISREAD torso lengths from its own landmark is the model's
# misreading on that frame, not the artist's convention for the joint: it learns no offset
LIMB_MISREAD = 0.5
_LIMB_PARENT = {"elbow_l": "shoulder_l", "wrist_l": "elbow_l", "elbow_r": "shoulder_r",
                "wrist_r": "elbow_r", "knee_l": "hip_l", "ankle_l": "knee_l",
                "knee_r": "hip_r", "ankle_r": "knee_r"}


def _perp(v):
    """v turned a quarter: (x, y) -> (-y, x)."""
    return np.array([-v[1], v[0]])


def landmark_frames(lm):
    """Every joint's (A, E1, E2), each (16, 2) float64, from landmarks lm (39, 2) pixels."""
    lm = np.asarray(lm, np.float64)
    shoulders = lm[list(SHOULDERS)].mean(axis=0)
    hips = lm[list(HIPS)].mean(axis=0)
    head = lm[list(HEAD)].mean(axis=0)
    torso = shoulders - hips                       # T, up the body
    across_sh = lm[SHOULDERS[0]] - lm[SHOULDERS[1]]  # left minus right shoulder
    across_hip = lm[HIPS[0]] - lm[HIPS[1]]
    a = np.empty((len(JOINTS), 2))
    e1 = np.empty((len(JOINTS), 2))
    e2 = np.empty((len(JOINTS), 2))

    def put(name, anchor, v1, v2):
        j = JOINT_INDEX[name]
        a[j], e1[j], e2[j] = anchor, v1, v2

    neck_dir = head - shoulders
    put("head_top", head, neck_dir, _perp(neck_dir))
    put("neck", shoulders, neck_dir, _perp(neck_dir))
    put("chest", shoulders, -torso, _perp(torso))
    put("pelvis", hips, torso, across_hip)
    for side in "lr":
        put(f"shoulder_{side}", lm[LIMB_LANDMARK[f"shoulder_{side}"]], torso, across_sh)
        put(f"hip_{side}", lm[LIMB_LANDMARK[f"hip_{side}"]], torso, across_hip)
    for name, parent in _LIMB_PARENT.items():
        bone = lm[LIMB_LANDMARK[name]] - lm[LIMB_LANDMARK[parent]]
        put(name, lm[LIMB_LANDMARK[name]], bone, _perp(bone))
    return a, e1, e2


class JointDefinitions:
    """The learned coefficients (16, 2) float64 of every joint (module docstring); zeros (each
    joint at its anchor point) until ``learn`` is called."""

    def __init__(self):
        self.coef = np.zeros((len(JOINTS), 2))

    def learn(self, lm, xy, joints=None):
        """Learn (a_j, b_j) of ``joints`` (indices; default all) from landmarks lm (39, 2) and
        our joints xy (16, 2) on the same frame, pixels."""
        lm = np.asarray(lm)
        a, e1, e2 = landmark_frames(lm)
        s2 = max(float(np.sum((lm[list(SHOULDERS)].mean(0) - lm[list(HIPS)].mean(0)) ** 2)), 1.0)
        for j in (range(len(JOINTS)) if joints is None else joints):
            limb = JOINTS[j] in _LIMB_PARENT
            if limb and (np.hypot(*(xy[j] - lm[LIMB_LANDMARK[JOINTS[j]]]))
                         > LIMB_MISREAD * np.sqrt(s2)):
                self.coef[j] = 0.0   # the model misread this limb here (LIMB_MISREAD)
                continue
            m = np.column_stack([e1[j], e2[j]])
            # c = (M^T M + lambda s^2 I)^-1 M^T (m - A)
            c = np.linalg.solve(m.T @ m + RIDGE * s2 * np.eye(2), m.T @ (xy[j] - a[j]))
            if limb:
                # |a E1 + b E2| = |c| |E1| (E2 is E1 turned): at most the cap times the bone
                norm = float(np.hypot(*c))
                if norm > LIMB_OFFSET_CAP:
                    c = c * (LIMB_OFFSET_CAP / norm)
            self.coef[j] = c

    def apply(self, lm):
        """Our 16 joints (16, 2) float64 pixels from landmarks lm (39, 2):
        x_j = A_j + a_j E1_j + b_j E2_j."""
        a, e1, e2 = landmark_frames(lm)
        return a + self.coef[:, :1] * e1 + self.coef[:, 1:] * e2
