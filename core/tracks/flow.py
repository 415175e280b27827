"""Measured image motion for the tracker (beyond the paper): dense optical flow between frames.

The block search finds each joint by appearance alone, so on a weakly textured or turning body
it can slide a little every frame (the trunk of a body turning from front to side, a shin
folding onto its thigh). Optical flow measures where the pixels of each block went, which the
appearance match does not see. ``BodyFlow`` computes DIS optical flow (OpenCV's
``cv2.DISOpticalFlow``) from the previous frame to the current one inside the body's crop box,
on a grey image downscaled by ``scale``, once per frame; ``segment_motion`` fits the motion of
a block's end points to the flow along its middle line:

    d(s) = (1 - s) d_anchor + s d_tip,   s = 0 at the anchor, 1 at the tip

(least squares over sample points at fractions s of the segment and a few offsets across it).
The tracker then uses the previous tip offset carried by that motion as a second measurement
of the tip beside the block match (``tracker.TrackerOptions.flow_share``).
"""

import cv2
import numpy as np

# the preset stops at pyramid level 2 (1/4 of the downscaled image), where a limb a few pixels
# wide vanishes; level 1 follows it (a limb swinging 8 deg/frame, tests/test_track_flow.py)
FINEST_LEVEL = 1
SEGMENT_SAMPLES = 9                      # sample points along a segment, s = 0 .. 1
SEGMENT_COLUMNS = (-0.25, 0.0, 0.25)     # offsets across it, fractions of the block width
# OpenCV's DIS reads out of bounds (a segmentation fault, not an exception) on images under 16
# rows wide or high at this preset (its patch is 8 pixels; a box clipped to a thin strip at the
# frame's edge is one): smaller boxes get no flow
MIN_FLOW_SIDE = 16


class BodyFlow:
    """Dense flow from the previous frame to the current one, inside a box around the body.

    scale: the grey images are downscaled by this factor before the flow (0 < scale <= 1);
    the DIS "ultrafast" preset is used, refined down to pyramid level ``FINEST_LEVEL``. After
    ``advance`` returns True, ``segment_motion`` answers for points inside that frame's box.
    """

    def __init__(self, *, scale=0.5):
        self.scale = float(scale)
        self._dis = cv2.DISOpticalFlow_create(cv2.DISOPTICAL_FLOW_PRESET_ULTRAFAST)
        self._dis.setFinestScale(FINEST_LEVEL)
        self._previous = None
        self._flow = None
        self._origin = np.zeros(2)

    def _grey(self, image):
        grey = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY) if image.ndim == 3 else image
        if self.scale == 1.0:
            return grey
        return cv2.resize(grey, None, fx=self.scale, fy=self.scale, interpolation=cv2.INTER_AREA)

    def advance(self, image, box):
        """Take the next frame, (H, W, 3) uint8 BGR (or (H, W) grey), and compute the flow from
        the previous frame inside ``box`` = (x0, y0, x1, y1) full-frame pixels. Returns whether
        a flow field is available (False on the first frame, or for a box whose downscaled
        width or height is under ``MIN_FLOW_SIDE`` pixels)."""
        current = self._grey(image)
        previous, self._previous = self._previous, current
        self._flow = None
        if previous is None or previous.shape != current.shape:
            return False
        h, w = current.shape
        x0, y0 = (max(int(np.floor(v * self.scale)), 0) for v in box[:2])
        x1, y1 = (min(int(np.ceil(v * self.scale)), limit) for v, limit in zip(box[2:], (w, h)))
        if x1 - x0 < MIN_FLOW_SIDE or y1 - y0 < MIN_FLOW_SIDE:
            return False
        self._flow = self._dis.calc(np.ascontiguousarray(previous[y0:y1, x0:x1]),
                                    np.ascontiguousarray(current[y0:y1, x0:x1]), None)
        self._origin = np.array([x0, y0], np.float64)
        return True

    def displacement(self, points):
        """Flow at points (N, 2) full-frame pixels of the previous frame, bilinear: (N, 2)
        float64, full-frame pixels (previous -> current frame)."""
        pts = (np.asarray(points, np.float64).reshape(-1, 2) * self.scale
               - self._origin).astype(np.float32)
        out = cv2.remap(self._flow, pts[:, :1].copy(), pts[:, 1:].copy(), cv2.INTER_LINEAR,
                        borderMode=cv2.BORDER_REPLICATE)
        return out.reshape(-1, 2).astype(np.float64) / self.scale

    def segment_motion(self, anchors, tips, widths):
        """Motion of K blocks' two ends: anchors, tips (K, 2) pixels on the previous frame,
        widths (K,) the blocks' widths in pixels. Returns (d_anchors, d_tips), each (K, 2)
        float64 pixels: per block the least-squares fit of d(s) = (1 - s) d_anchor + s d_tip
        to the flow at the sample points along it."""
        anchors = np.asarray(anchors, np.float64).reshape(-1, 2)
        axes = np.asarray(tips, np.float64).reshape(-1, 2) - anchors
        lengths = np.maximum(np.hypot(axes[:, 0], axes[:, 1]), 1e-6)
        across = np.stack([-axes[:, 1], axes[:, 0]], axis=1) / lengths[:, None]
        # sample point (s, c): anchor + s (tip - anchor) + c width n, n the unit normal
        points = (anchors[:, None] + _S[None, :, None] * axes[:, None]
                  + (_C[None, :] * np.reshape(widths, (-1, 1)))[:, :, None] * across[:, None])
        flow = self.displacement(points.reshape(-1, 2)).reshape(len(anchors), len(_S), 2)
        # [d_anchor; d_tip] = (A^T A)^-1 A^T d,  A = [1 - s, s] (the same for every block)
        ends = np.einsum("es,ksc->kec", _FIT, flow)
        return ends[:, 0], ends[:, 1]


_S = np.repeat(np.linspace(0.0, 1.0, SEGMENT_SAMPLES), len(SEGMENT_COLUMNS))
_C = np.tile(SEGMENT_COLUMNS, SEGMENT_SAMPLES)
_FIT = np.linalg.pinv(np.stack([1.0 - _S, _S], axis=1))   # (2, samples), least squares
