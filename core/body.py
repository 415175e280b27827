"""The 16-joint human model of the paper (section 2, figure 2): names, hierarchy, proportions.

Joint names and their order are those of the benchmark formats (tracks.json, skeleton.json).
``_l`` is the person's own left.

Proportions are fractions of the standing height H from Drillis and Contini (1966), "Body segment
parameters", as tabulated in D. A. Winter, *Biomechanics and Motor Control of Human Movement*
(4th ed., 2009), figure 4.1: chin 0.870 H, shoulder 0.818 H, chest (nipple line) 0.720 H,
hip joint 0.530 H, knee 0.285 H, ankle 0.039 H; upper arm 0.186 H, forearm 0.146 H, thigh 0.245 H,
shank 0.246 H; shoulder width 0.259 H, hip width 0.191 H. Joint centres lie inside the body's
outline, so the shoulder and hip joint spacings below are narrower than those outline widths
(0.200 H and 0.110 H); the pelvis joint sits midway between the hips, 0.020 H above them.
"""

import math

import numpy as np

from .errors import VidmocapError

JOINTS = (
    "head_top", "neck", "chest", "pelvis",
    "shoulder_l", "elbow_l", "wrist_l",
    "shoulder_r", "elbow_r", "wrist_r",
    "hip_l", "knee_l", "ankle_l",
    "hip_r", "knee_r", "ankle_r",
)
JOINT_INDEX = {name: i for i, name in enumerate(JOINTS)}

# The 15 bones as (bone name, head joint, tail joint): a tree rooted at the pelvis.
# Bone names are also the armature's bone names in Blender.
BONES = (
    ("spine", "pelvis", "chest"),
    ("neck", "chest", "neck"),
    ("head", "neck", "head_top"),
    ("clavicle_l", "chest", "shoulder_l"),
    ("upper_arm_l", "shoulder_l", "elbow_l"),
    ("forearm_l", "elbow_l", "wrist_l"),
    ("clavicle_r", "chest", "shoulder_r"),
    ("upper_arm_r", "shoulder_r", "elbow_r"),
    ("forearm_r", "elbow_r", "wrist_r"),
    ("hip_l", "pelvis", "hip_l"),
    ("thigh_l", "hip_l", "knee_l"),
    ("shin_l", "knee_l", "ankle_l"),
    ("hip_r", "pelvis", "hip_r"),
    ("thigh_r", "hip_r", "knee_r"),
    ("shin_r", "knee_r", "ankle_r"),
)
BONE_BY_TAIL = {tail: (name, head) for name, head, tail in BONES}
ROOT_JOINT = "pelvis"

# Parent of every joint but the root (the head joint of the bone that ends in it).
PARENT = {tail: head for _name, head, tail in BONES}

# The shoulders-chest key triangle of the calibration (section 4).
KEY_TRIANGLE = ("shoulder_l", "shoulder_r", "chest")

# Left/right pairs, for mirroring and label checks.
MIRROR = {"shoulder_l": "shoulder_r", "elbow_l": "elbow_r", "wrist_l": "wrist_r",
          "hip_l": "hip_r", "knee_l": "knee_r", "ankle_l": "ankle_r"}
MIRROR.update({v: k for k, v in list(MIRROR.items())})

# A rest pose in metres for a person of height 1 (Z up, X to the person's left, Y forward:
# the person faces -Y), feet at Z = 0. Built from the proportions in the module docstring.
_SHOULDER_HALF = 0.100
_HIP_HALF = 0.055
REST_POSE_UNIT = {
    "head_top": (0.0, 0.0, 1.000),
    "neck": (0.0, 0.0, 0.870),
    "chest": (0.0, 0.0, 0.720),
    "pelvis": (0.0, 0.0, 0.550),
    "shoulder_l": (_SHOULDER_HALF, 0.0, 0.818),
    "elbow_l": (_SHOULDER_HALF, 0.0, 0.818 - 0.186),
    "wrist_l": (_SHOULDER_HALF, 0.0, 0.818 - 0.186 - 0.146),
    "shoulder_r": (-_SHOULDER_HALF, 0.0, 0.818),
    "elbow_r": (-_SHOULDER_HALF, 0.0, 0.818 - 0.186),
    "wrist_r": (-_SHOULDER_HALF, 0.0, 0.818 - 0.186 - 0.146),
    "hip_l": (_HIP_HALF, 0.0, 0.530),
    "knee_l": (_HIP_HALF, 0.0, 0.285),
    "ankle_l": (_HIP_HALF, 0.0, 0.039),
    "hip_r": (-_HIP_HALF, 0.0, 0.530),
    "knee_r": (-_HIP_HALF, 0.0, 0.285),
    "ankle_r": (-_HIP_HALF, 0.0, 0.039),
}

# The standing heights the model is for, m, inclusive (a toddler to the tallest adults): the
# solve refuses others (check_height) and the panel's Subject Height keeps inside them.
HEIGHT_RANGE_M = (0.5, 2.5)

# Block width as a fraction of the bone's image length, per bone (the paper's n/m of section 3.1):
# the width of the body part around the bone, from the same anthropometric source.
BLOCK_WIDTH_RATIO = {
    "head": 0.75,
    "neck": 1.00,
    "spine": 1.00,
    "clavicle_l": 0.80, "clavicle_r": 0.80,
    "upper_arm_l": 0.45, "upper_arm_r": 0.45,
    "forearm_l": 0.40, "forearm_r": 0.40,
    "hip_l": 1.20, "hip_r": 1.20,
    "thigh_l": 0.45, "thigh_r": 0.45,
    "shin_l": 0.35, "shin_r": 0.35,
}


def bone_lengths(height_m=1.75):
    """Bone lengths in metres for a person of ``height_m`` metres: {bone name: float}."""
    out = {}
    for name, head, tail in BONES:
        a, b = REST_POSE_UNIT[head], REST_POSE_UNIT[tail]
        out[name] = height_m * math.dist(a, b)
    return out


def bone_lengths_over_frames(xyz):
    """Length of each of the 15 BONES on every frame: (F, 15) float64, in the units of xyz
    (F, 16, 3)."""
    xyz = np.asarray(xyz, dtype=np.float64)
    heads = [JOINT_INDEX[head] for _name, head, _tail in BONES]
    tails = [JOINT_INDEX[tail] for _name, _head, tail in BONES]
    return np.linalg.norm(xyz[:, tails] - xyz[:, heads], axis=2)


def check_height(height_m):
    """Raise VidmocapError unless ``height_m`` is a finite standing height inside HEIGHT_RANGE_M
    (metres)."""
    low, high = HEIGHT_RANGE_M
    if not (math.isfinite(height_m) and low <= height_m <= high):
        raise VidmocapError(f"height {height_m} m: expected a standing height between {low} and "
                            f"{high} m")
