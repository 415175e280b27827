"""The model's landmarks as our 16 joints, where a landmark (or a mean of landmarks) stands for one.

The 12 limb joints have a landmark each (MediaPipe's shoulders, elbows, wrists, hips, knees,
ankles; the person's own left is MediaPipe's "left" too). head_top, neck, chest and pelvis have
none: here they are stand-ins built from the landmarks (the ears' and eyes' mean for the head, the
shoulders' and hips' centres for the trunk), good for directions and depth order, not positions.
In 2D the tracker learns each joint's own relation to the landmarks from the artist's markers
instead (``core.tracks.fusion``).
"""

import numpy as np

from ...body import JOINTS
from .blazepose import LANDMARK_NAMES

_L = {name: i for i, name in enumerate(LANDMARK_NAMES)}
# our limb joint -> the model's landmark
LIMB_LANDMARK = {
    "shoulder_l": _L["left_shoulder"], "elbow_l": _L["left_elbow"], "wrist_l": _L["left_wrist"],
    "shoulder_r": _L["right_shoulder"], "elbow_r": _L["right_elbow"], "wrist_r": _L["right_wrist"],
    "hip_l": _L["left_hip"], "knee_l": _L["left_knee"], "ankle_l": _L["left_ankle"],
    "hip_r": _L["right_hip"], "knee_r": _L["right_knee"], "ankle_r": _L["right_ankle"],
}
HEAD = tuple(_L[n] for n in ("left_ear", "right_ear", "left_eye", "right_eye"))
SHOULDERS = (_L["left_shoulder"], _L["right_shoulder"])
HIPS = (_L["left_hip"], _L["right_hip"])
# which landmark indices swap when the body's sides are exchanged (left <-> right)
MIRROR = np.array([LANDMARK_NAMES.index(n.replace("left", "@").replace("right", "left")
                                        .replace("@", "right")) for n in LANDMARK_NAMES]
                  + list(range(len(LANDMARK_NAMES), 39)))


def joints_from_landmarks(points):
    """Our 16 joints from the model's landmarks.

    points: (39, D) float (D = 2 image pixels or 3 world metres). Returns (16, D) float64 in
    ``JOINTS`` order: limb joints at their landmark; pelvis at the hips' centre; chest midway
    between the shoulders' and the hips' centres, a third of the way down; neck at the shoulders'
    centre moved a fifth of the trunk towards the head; head_top the head's centre moved half of
    its distance to the neck beyond it.
    """
    p = np.asarray(points, np.float64)
    out = np.empty((len(JOINTS), p.shape[1]))
    for name, k in LIMB_LANDMARK.items():
        out[JOINTS.index(name)] = p[k]
    shoulders = p[list(SHOULDERS)].mean(axis=0)
    hips = p[list(HIPS)].mean(axis=0)
    head = p[list(HEAD)].mean(axis=0)
    out[JOINTS.index("pelvis")] = hips
    out[JOINTS.index("chest")] = shoulders + (hips - shoulders) / 3.0
    neck = shoulders + (shoulders - hips) / 5.0
    out[JOINTS.index("neck")] = neck
    out[JOINTS.index("head_top")] = head + (head - neck) / 2.0
    return out
