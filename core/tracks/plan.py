"""Which block tracks which joint, in which order (sections 3.1-3.2, top to bottom).

Each tracked part is a morph-block between an anchor joint and a tip joint:
- the head block runs from head_top down to the neck and is free (position, angle, length,
  width), the root of the search; the neck is its lower end;
- the trunk block runs from the neck to the pelvis, anchored at the tracked neck; the chest is
  placed on the trunk by its frame-one position in the trunk's own frame;
- shoulders and hips hang from the chest and the pelvis, predicted by the trunk's motion;
- each limb block is anchored at its tracked parent joint and searched over its tip.

Width ratios are those of ``skeleton.BLOCK_WIDTH_RATIO`` (fractions of the bone's anatomical
length); the trunk block is measured neck-to-pelvis, so its width is the shoulder/hip width
over that length (0.259 H and 0.191 H over 0.32 H, about 0.7). ``extension`` lets a block run
past its tip (head block into the neck, forearm into the hand, shin into the foot): the
change of colour there pins the block's length down. Region weights W_1 > W_2 (equation 5):
the centre of a block changes less than its margin, where the background shows through.
"""

import math
from dataclasses import dataclass

from ..body import BLOCK_WIDTH_RATIO, REST_POSE_UNIT


@dataclass(frozen=True)
class Part:
    """One tracked block from ``anchor`` to ``tip`` (the joint it finds). The block whose anchor
    is head_top is the free head block: head_top is searched too and the neck is its end."""
    tip: str
    anchor: str
    width_ratio: float
    extension: float
    centre_weight: float = 2.0
    margin_weight: float = 1.0
    width_follows_length: bool = False
    search_ratio: float = 0.6     # search radius as a fraction of the anatomical length
    min_length: float = 0.3       # length limits as fractions of the anatomical length
    max_length: float = 1.3
    length_prior: float = 1.0     # multiplies the tracker's length priors for this part
    min_fold_deg: float = 0.0     # smallest angle at the anchor between this block and its
    #                               parent block (0: any); below it the match is penalised


TRUNK_WIDTH_RATIO = 0.7
KNEE_MIN_FOLD_DEG = 40.0

PARTS = (
    Part("neck", "head_top", BLOCK_WIDTH_RATIO["head"], 0.15, width_follows_length=True,
         search_ratio=0.5),
    Part("pelvis", "neck", TRUNK_WIDTH_RATIO, 0.08, width_follows_length=True,
         search_ratio=0.25, min_length=0.6, max_length=1.2, length_prior=5.0),
    Part("shoulder_l", "chest", BLOCK_WIDTH_RATIO["clavicle_l"], 0.0, search_ratio=0.3,
         min_length=0.3, max_length=1.5),
    Part("shoulder_r", "chest", BLOCK_WIDTH_RATIO["clavicle_r"], 0.0, search_ratio=0.3,
         min_length=0.3, max_length=1.5),
    Part("hip_l", "pelvis", BLOCK_WIDTH_RATIO["hip_l"], 0.0, search_ratio=0.3,
         min_length=0.2, max_length=1.8),
    Part("hip_r", "pelvis", BLOCK_WIDTH_RATIO["hip_r"], 0.0, search_ratio=0.3,
         min_length=0.2, max_length=1.8),
    Part("elbow_l", "shoulder_l", BLOCK_WIDTH_RATIO["upper_arm_l"], 0.0),
    Part("wrist_l", "elbow_l", BLOCK_WIDTH_RATIO["forearm_l"], 0.3),
    Part("elbow_r", "shoulder_r", BLOCK_WIDTH_RATIO["upper_arm_r"], 0.0),
    Part("wrist_r", "elbow_r", BLOCK_WIDTH_RATIO["forearm_r"], 0.3),
    Part("knee_l", "hip_l", BLOCK_WIDTH_RATIO["thigh_l"], 0.0),
    Part("ankle_l", "knee_l", BLOCK_WIDTH_RATIO["shin_l"], 0.2, min_fold_deg=KNEE_MIN_FOLD_DEG),
    Part("knee_r", "hip_r", BLOCK_WIDTH_RATIO["thigh_r"], 0.0),
    Part("ankle_r", "knee_r", BLOCK_WIDTH_RATIO["shin_r"], 0.2, min_fold_deg=KNEE_MIN_FOLD_DEG),
)


def _stages(parts):
    """Part indices grouped by when their anchor is known: stage 0 the head block, then each
    part one stage after the part whose tip is its anchor (the chest is placed with the
    pelvis). Parts of one stage do not depend on each other (sibling limbs)."""
    found_in = {"head_top": -1, "chest": None}
    stage_of = []
    for part in parts:
        anchor = "pelvis" if part.anchor == "chest" else part.anchor
        stage_of.append(found_in[anchor] + 1)
        found_in[part.tip] = stage_of[-1]
    return tuple(tuple(i for i, s in enumerate(stage_of) if s == stage)
                 for stage in range(max(stage_of) + 1))


# (head,), (trunk,), (shoulders, hips), (elbows, knees), (wrists, ankles) as indices of PARTS
STAGES = _stages(PARTS)


def anatomical_length(a, b):
    """Distance between two joints of the unit-height rest pose (fractions of the height)."""
    return math.dist(REST_POSE_UNIT[a], REST_POSE_UNIT[b])
