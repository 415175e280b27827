"""What both trackers check and take from their inputs before the first frame.

In: a VideoSource, the frame-one Markers, the frame range and keyframes {frame: {joint: (x, y)}}.
Out: the checked range, the keyframes by joint index, and the starting joints (the markers with a
keyframe on the first frame applied). Bad input raises VidmocapError naming the frame or joint.
"""

import numpy as np

from ..errors import VidmocapError
from ..body import JOINT_INDEX


def run_inputs(source, markers, *, first=None, last=None, keyframes=None):
    """Returns (first, last, keyed, start_xy): first/last 1-based inclusive frames (first
    defaults to the markers' frame, which it must be); keyed {frame: {joint index: (2,) float64
    px}} for the keyframes inside the range; start_xy (16, 2) float64 px."""
    first, last = source.frame_range(markers.frame if first is None else first, last)
    if markers.frame != first:
        raise VidmocapError(f"markers are on frame {markers.frame}, but tracking starts on "
                            f"frame {first}")
    if tuple(markers.image_size) != tuple(source.size):
        raise VidmocapError(f"markers are for a {markers.image_size[0]}x"
                            f"{markers.image_size[1]} image, the clip is "
                            f"{source.size[0]}x{source.size[1]}")
    keyed = {}
    for frame, points in (keyframes or {}).items():
        for name in points:
            if name not in JOINT_INDEX:
                raise VidmocapError(f"keyframe {frame}: unknown joint {name!r}")
        if first <= int(frame) <= last and points:
            keyed[int(frame)] = {JOINT_INDEX[n]: np.asarray(p, np.float64)
                                 for n, p in points.items()}
    start_xy = np.asarray(markers.xy, np.float64).copy()
    for j, p in keyed.get(first, {}).items():
        start_xy[j] = p
    return first, last, keyed, start_xy
