"""The rise limit: shoulders and hips keep their height along the trunk.

Beyond the paper. A shoulder's block is short and hangs from the chest, a hip's from the pelvis;
on a body that turns, the far shoulder's block can slide down the arm or the flank, below the
chest, and drag its arm with it. How far a shoulder sits below the neck (a hip below it, past the pelvis) along the trunk's
axis, in trunk lengths, changes little from any side of the body, since both run along the
body's up (the reconstruction's key-triangle shape rests on the same fact, core.skeleton.bone_lengths).
In the bench's motion-capture ground truth it stays within the default slack of the marked
frame's on nearly every frame (docs/history.md). A candidate whose height along the trunk lies further than a slack
from the marked frame's pays
weight x (excess / scale)^2, times the part's typical D like the tracker's other priors
(TrackerOptions.rise_weight, rise_slack, rise_scale). A keyframe that keys a shoulder or hip
moves its reference to the keyed height.

Points are image pixels, (K, 2) float64 for K candidates; trunk frames are
core.tracks.geometry.trunk_frame's (origin at the neck, unit axis towards the pelvis, normal,
length px).
"""

import numpy as np

from ..body import JOINT_INDEX
from .geometry import trunk_frame

NECK, PELVIS = JOINT_INDEX["neck"], JOINT_INDEX["pelvis"]
# the joints the limit holds: the ones placed on the trunk
HELD = tuple(JOINT_INDEX[name] for name in ("shoulder_l", "shoulder_r", "hip_l", "hip_r"))


def along_trunk(points, frame):
    """(K,) the points' (K, 2) px coordinate along the trunk's axis, in trunk lengths from
    the neck (0 at the neck, 1 at the pelvis)."""
    origin, u, _v, length = frame
    return ((points - origin) @ u) / length


def rise_excess(points, frame, marked, slack):
    """(K,) >= 0: how far (trunk lengths) each point's height along the trunk lies beyond
    ``slack`` from ``marked``, its height on the marked frame."""
    return np.maximum(np.abs(along_trunk(points, frame) - marked) - slack, 0.0)


class RiseLimit:
    """The limit of one tracking run: the held joints' heights on the marked frame xy (16, 2)
    px, and the cost's weight, slack and scale (trunk lengths)."""

    def __init__(self, xy, *, weight, slack, scale):
        frame = trunk_frame(xy[NECK], xy[PELVIS])
        self.marked = {j: float(along_trunk(xy[j][None], frame)[0]) for j in HELD}
        self.weight, self.slack, self.scale = weight, slack, scale

    def rekey(self, pos, keyed):
        """A keyframe's joints are authoritative: each held joint keyed (keyed (16,) bool) takes
        its height on the keyframe's trunk (pos (16, 2) frame px, the keyed pose) as the new
        reference, so the limit does not pull a correction back."""
        frame = trunk_frame(pos[NECK], pos[PELVIS])
        for joint in self.marked:
            if keyed[joint]:
                self.marked[joint] = float(along_trunk(pos[joint][None], frame)[0])

    def cost(self, joint, pos, offset):
        """None for a joint the limit does not hold (or weight 0); else the cost function of
        candidate tips (K, 2) in crop pixels -> (K,), on this frame's trunk (pos (16, 2) frame
        px, its neck and pelvis found) in a crop whose corner is at ``offset`` (2,) px."""
        if joint not in self.marked or self.weight <= 0:
            return None
        origin, u, v, length = trunk_frame(pos[NECK], pos[PELVIS])
        frame = (origin - offset, u, v, length)
        marked, weight, slack, scale = self.marked[joint], self.weight, self.slack, self.scale
        return lambda points: weight * (rise_excess(points, frame, marked, slack) / scale) ** 2
