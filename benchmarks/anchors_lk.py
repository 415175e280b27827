"""Anchor: OpenCV's pyramidal Lucas-Kanade, one point per joint from the frame-one markers.

Settings a user would pick: a 21x21 window, 3 pyramid levels (maxLevel=2 above the full image),
30 iterations or 0.01 px, and a forward-backward check (track t -> t+1, then back t+1 -> t; a
point whose round trip misses its start by more than FB_MAX_PX is lost). A lost point is not
re-acquired: it keeps its last position with confidence 0, as a point tracker's user would see it.
"""

import cv2
import numpy as np

from core.io.formats import Tracks

WINDOW = (21, 21)
MAX_LEVEL = 2
CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 30, 0.01)
FB_MAX_PX = 1.0  # the round-trip test of OpenCV's own samples/python/lk_track.py


def track_lk(source, markers):
    """Track the 16 markers through every frame of source (from markers.frame to the end).

    source: a core.io.video.VideoSource-like object; markers: core.io.formats.Markers.
    Returns Tracks (confidence 1 while a point lives, 0 once it is lost).
    """
    first, last = source.frame_range(markers.frame, None)
    count = last - first + 1
    xy = np.empty((count, len(markers.xy), 2))
    confidence = np.zeros((count, len(markers.xy)))
    xy[0], confidence[0] = markers.xy, 1.0
    alive = np.ones(len(markers.xy), bool)
    previous = None
    for k, (_number, image) in enumerate(source.frames(first, last)):
        grey = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        if previous is not None:
            xy[k] = xy[k - 1]
            if alive.any():
                points = xy[k - 1, alive].astype(np.float32).reshape(-1, 1, 2)
                forward, ok_f, _ = cv2.calcOpticalFlowPyrLK(previous, grey, points, None,
                                                            winSize=WINDOW, maxLevel=MAX_LEVEL,
                                                            criteria=CRITERIA)
                back, ok_b, _ = cv2.calcOpticalFlowPyrLK(grey, previous, forward, None,
                                                         winSize=WINDOW, maxLevel=MAX_LEVEL,
                                                         criteria=CRITERIA)
                # forward-backward error: || back(forward(p)) - p ||
                round_trip = np.linalg.norm((back - points).reshape(-1, 2), axis=1)
                ok = (ok_f.ravel() == 1) & (ok_b.ravel() == 1) & (round_trip <= FB_MAX_PX)
                index = np.flatnonzero(alive)
                xy[k, index[ok]] = forward.reshape(-1, 2)[ok]
                confidence[k, index[ok]] = 1.0
                alive[index[~ok]] = False
        previous = grey
    return Tracks(image_size=tuple(source.size), fps=source.fps,
                  frames=np.arange(first, last + 1, dtype=np.int64), xy=xy, confidence=confidence)
