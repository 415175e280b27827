"""Frame sources for timing and memory runs (the same interface as core.io.video.VideoSource).

``DecodedClip`` decodes a clip once into memory so a tracker's frames-per-second excludes video
decoding; ``write_ping_pong_clip`` makes a longer movie from a short one (forward, backward,
forward, ...) so memory can be measured against clip length with the real streaming reader.
"""

import time

import cv2

from core.errors import VidmocapError
from core.io.video import open_video


class DecodedClip:
    """All frames of a clip held in memory; attributes and methods as core.io.video.VideoSource.

    decode_seconds: wall time the decoding took.
    """

    def __init__(self, path):
        source = open_video(path)
        self.path = source.path
        self.size = source.size
        self.fps = source.fps
        start = time.perf_counter()
        self._images = [image for _number, image in source.frames()]
        self.decode_seconds = time.perf_counter() - start
        self.frame_count = len(self._images)

    def frame_range(self, first=None, last=None):
        first = 1 if first is None else int(first)
        last = self.frame_count if last is None else int(last)
        if first < 1 or last > self.frame_count or first > last:
            raise VidmocapError(f"{self.path}: frame range {first}:{last} outside 1:{self.frame_count}")
        return first, last

    def frames(self, first=None, last=None):
        """Yield (frame number, (H, W, 3) uint8 BGR image), 1-based, from memory."""
        first, last = self.frame_range(first, last)
        for number in range(first, last + 1):
            yield number, self._images[number - 1]

    def read(self, number):
        return self._images[number - 1]


def write_ping_pong_clip(path, out_path, frame_count):
    """Write a movie of frame_count frames: the clip forwards, backwards, forwards... (mp4v).

    Consecutive frames always stay neighbours in the original, so the motion stays trackable.
    Returns out_path.
    """
    source = open_video(path)
    images = [image for _number, image in source.frames()]
    period = 2 * len(images) - 2
    writer = cv2.VideoWriter(out_path, cv2.VideoWriter_fourcc(*"mp4v"), source.fps, source.size)
    try:
        for k in range(frame_count):
            phase = k % period
            writer.write(images[phase if phase < len(images) else period - phase])
    finally:
        writer.release()
    return out_path
