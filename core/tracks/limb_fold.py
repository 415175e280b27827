"""The fold limit: a cost that stops a limb block folding back onto its parent block.

Beyond the paper. The tracker places one block per part per frame; where a limb is one colour
from end to end (a leg in jeans), the lower block can fold back onto the upper one (the shin
lying on the thigh, the ankle found at the crotch), match it as well as its own place and
never come back. The angle at the middle joint between the two blocks (knee: shin against
thigh) below a limit (``plan.Part.min_fold_deg``) is penalised, hinged on the cosine,
and added to a candidate's D like the tracker's other priors.

Points are image pixels, (K, 2) float64 for K candidates.
"""

import numpy as np


def fold_hinge(points, anchor, parent, cos_limit):
    """(K,) in 0..1: how far the angle at ``anchor`` (2,) between the blocks to ``points``
    (K, 2) and to ``parent`` (2,) lies below the limit whose cosine is ``cos_limit`` (0 at or
    above the limit, 1 when folded flat onto the parent), measured on the cosine."""
    u = parent - anchor
    v = points - anchor
    cos = (v @ u) / np.maximum(np.hypot(v[:, 0], v[:, 1]) * np.hypot(*u), 1e-6)
    return np.maximum(cos - cos_limit, 0.0) / (1.0 - cos_limit)
