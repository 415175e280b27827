"""Does the tracker still hold each joint? A loss detector beside the ratio (beyond the paper).

The tracker adapts on the similarity ratio S / S_typical (S_typical the median S of the part's
last reliable matches). As a reported confidence that ratio ratchets: once a part's D drifts
above its early level, S_typical stops updating and the part reads "unreliable" for the rest of
the clip where it is right, while a block that slid onto a wrong, similar-looking place keeps a
high ratio. ``LossDetector`` scores each part on evidence that does not ratchet
and passes it down the chain:

    flow_c  = clip(1 - max(g - slack, 0) / span, 0, 1)
        g: the gap between the block match's tip and the tip carried by the optical flow
        (``flow``, the tracker's second measurement), in part lengths (0 without flow);
    level_c = clip(D_start / D, 0, 1) ** level_power
        D: this frame's match cost (equation 4's 1 / S, without the priors); D_start: the
        median D of the part's first ``start_frames`` matches;
    own     = flow_c x level_c
    held(tip) = min(own, held(anchor))       (1 on a keyed joint)

A joint cannot be held better than the joint its block hangs from. The tracker interpolates the
short runs it scores low (section 3.2, ``TrackingRun.held``); the tracks' ``confidence`` stays
the ratio, on which the 3D solve was tuned. Measured as a classifier of lost joint-frames on
the bench (``benchmarks/loss_detector.py``; docs/history.md).
"""

import numpy as np

from ..errors import VidmocapError


class LossDetector:
    """Each part's own evidence of being held, turned into a score per joint (``held``).

    tips, anchors: joint indices of each part's tip and anchor, in tracking order (a part's
    anchor is an earlier part's tip, a joint placed with one, or the root); slack, span: the
    flow gap (part lengths) under which it costs nothing and over which it takes flow_c from 1
    to 0; start_frames: matches that fix D_start; level_power: the exponent of the D term;
    placed: {joint: source joint} for joints placed with a part rather than matched (head_top
    with the neck, the chest on the trunk): they take the source's confidence.
    """

    def __init__(self, tips, anchors, *, slack=0.05, span=0.4, start_frames=5, level_power=0.5,
                 placed=None):
        if len(tips) != len(anchors):
            raise VidmocapError(f"{len(tips)} tips but {len(anchors)} anchors")
        if span <= 0 or slack < 0 or start_frames < 1 or level_power < 0:
            raise VidmocapError(f"loss detector slack {slack}, span {span}, start_frames "
                                f"{start_frames}, level_power {level_power}: expected slack "
                                ">= 0, span > 0, start_frames >= 1, level_power >= 0")
        self.tips = list(tips)
        self.anchors = list(anchors)
        self.slack = float(slack)
        self.span = float(span)
        self.start_frames = int(start_frames)
        self.level_power = float(level_power)
        self.placed = dict(placed or {})
        self._start_d = [[] for _ in self.tips]
        self.own = np.ones(len(self.tips))   # each part's own confidence on the last frame

    def part_confidence(self, i, d, flow_gap):
        """Part i's own confidence in [0, 1] from this frame's D (colour units; inf or nan: no
        admissible match) and flow gap (part lengths; nan: no flow). Updates D_start."""
        gap = float(flow_gap) if np.isfinite(flow_gap) else 0.0
        flow_c = float(np.clip(1.0 - max(gap - self.slack, 0.0) / self.span, 0.0, 1.0))
        if not np.isfinite(d):
            return 0.0
        start = self._start_d[i]
        if len(start) < self.start_frames:
            start.append(float(d))
        level_c = float(np.clip(np.median(start) / max(d, 1e-6), 0.0, 1.0)) ** self.level_power
        return flow_c * level_c

    def update(self, d, flow_gaps, keyed):
        """Held score (J,) float64 in [0, 1] of this frame's joints.

        d: (J,) D of each part's match at its tip joint; flow_gaps: (J,) the match-to-flow gap
        at each tip (nan where there is none); keyed: (J,) bool, joints an artist fixed on this
        frame (1, and their children hang from a held joint). Placed joints take their
        source's score; a joint that is no part's tip and not placed gets 1.
        """
        conf = np.ones(len(d))
        for i, (tip, anchor) in enumerate(zip(self.tips, self.anchors)):
            self.own[i] = self.part_confidence(i, d[tip], flow_gaps[tip])
            conf[tip] = 1.0 if keyed[tip] else min(self.own[i], conf[anchor])
            for joint, source in self.placed.items():
                if source == tip:
                    conf[joint] = 1.0 if keyed[joint] else conf[tip]
        return conf
