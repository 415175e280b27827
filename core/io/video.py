"""Streamed video input: movie files and image sequences, one frame at a time.

A clip is never held in memory whole: ``VideoSource.frames`` decodes frame after frame, so memory
stays flat in the clip's length. Frames are numbered from 1, as in Blender's clip editor.
Images come out as (H, W, 3) uint8 arrays in OpenCV's BGR order.

A clip is a movie file, a folder of images, a glob or printf pattern (``frames/%05d.png``), or
the first image of a numbered sequence (``frames/00001.png``), read as Blender's Clip Editor
reads it: that image is frame 1, and the sequence goes on through the files of the same name
with the next numbers (``00002.png``, ...) up to the first number missing.
"""

import contextlib
import glob
import os
import re

import cv2

from ..errors import VidmocapError

IMAGE_EXTENSIONS = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp", ".exr", ".webp")


# OpenCV's FFmpeg reads its log level from OPENCV_FFMPEG_LOGLEVEL once, when it first opens a
# movie: set before that, FFmpeg's own lines ("moov atom not found" for a garbage or empty movie)
# stay out of what the user sees; our one-line errors say what is wrong instead. -8 is FFmpeg's
# AV_LOG_QUIET; a level the user set is kept.
os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")
# OpenCV's own log level that prints nothing (cv::utils::logging::LOG_LEVEL_SILENT)
_OPENCV_SILENT = 0


def _natural_key(path):
    return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", os.path.basename(path))]


@contextlib.contextmanager
def quiet_decoders():
    """Silence OpenCV's own log lines ("[ WARN:0@0.1] ... can't open/read file") while probing a
    file; the level before is restored after."""
    before = cv2.getLogLevel()
    cv2.setLogLevel(_OPENCV_SILENT)
    try:
        yield
    finally:
        cv2.setLogLevel(before)


def numbered_sequence(path):
    """The files of the image sequence that starts at image ``path`` (``frames/00001.png``):
    [path, the same name with the next number, ...] up to the first number missing, the number
    written with at least as many digits as in ``path`` (Blender's Clip Editor's rule).
    A name without a number before its extension is a sequence of itself alone."""
    folder, name = os.path.split(path)
    match = re.fullmatch(r"(.*?)(\d+)(\.[^.]+)", name)
    if not match:
        return [path]
    head, digits, tail = match.groups()
    files = []
    number = int(digits)
    while True:
        candidate = os.path.join(folder, f"{head}{number:0{len(digits)}d}{tail}")
        if not os.path.isfile(candidate):
            return files
        files.append(candidate)
        number += 1


class VideoSource:
    """A movie file, a folder of images, a glob/printf pattern of images (``frames/%05d.png``) or
    the first image of a numbered sequence (``frames/00001.png``, ``numbered_sequence``).

    Attributes: path; size (W, H) int, pixels; fps float; frame_count int.
    """

    def __init__(self, path, *, fps=None):
        self.path = str(path)
        self._images = None
        if os.path.isdir(self.path):
            files = [f for f in glob.glob(os.path.join(self.path, "*"))
                     if f.lower().endswith(IMAGE_EXTENSIONS)]
            self._images = sorted(files, key=_natural_key)
            if not self._images:
                raise VidmocapError(f"{self.path}: folder holds no images")
        elif any(ch in self.path for ch in "*?[") or re.search(r"%0?\d*d", self.path):
            pattern = re.sub(r"%0?\d*d", "*", self.path)
            self._images = sorted(glob.glob(pattern), key=_natural_key)
            if not self._images:
                raise VidmocapError(f"{self.path}: no images match")
        elif not os.path.exists(self.path):
            raise VidmocapError(f"{self.path}: no such clip")
        elif self.path.lower().endswith(IMAGE_EXTENSIONS):
            self._images = numbered_sequence(self.path)
            if len(self._images) < 2:
                raise VidmocapError(
                    f"{self.path}: one image, not a clip; give a movie, a folder of images or "
                    "the first image of a numbered sequence (frames/00001.png)")
        if self._images is not None:
            with quiet_decoders():
                first = cv2.imread(self._images[0], cv2.IMREAD_COLOR)
            if first is None:
                raise VidmocapError(f"{self._images[0]}: not a readable image")
            self.size = (first.shape[1], first.shape[0])
            self.fps = float(fps or 30.0)
            self.frame_count = len(self._images)
        else:
            with quiet_decoders():
                cap = cv2.VideoCapture(self.path)
                ok, first = cap.read() if cap.isOpened() else (False, None)
            if not ok:
                cap.release()
                raise VidmocapError(f"{self.path}: not a readable movie or image sequence")
            self.size = (first.shape[1], first.shape[0])
            self.fps = float(fps or cap.get(cv2.CAP_PROP_FPS) or 30.0)
            count = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
            cap.release()
            self.frame_count = count if count > 0 else self._count_frames()

    def _count_frames(self):
        with quiet_decoders():
            cap = cv2.VideoCapture(self.path)
        n = 0
        while cap.grab():
            n += 1
        cap.release()
        return n

    def frame_range(self, first=None, last=None):
        """Clamp-free check of a 1-based inclusive range; returns (first, last).

        Raises VidmocapError for an empty range or one outside the clip.
        """
        first = 1 if first is None else int(first)
        last = self.frame_count if last is None else int(last)
        if first < 1 or last > self.frame_count or first > last:
            raise VidmocapError(
                f"{self.path}: frame range {first}:{last} is empty or outside the clip's frames "
                f"1:{self.frame_count}")
        return first, last

    def frames(self, first=None, last=None):
        """Yield (frame number, (H, W, 3) uint8 BGR image) for frames first..last, in order."""
        first, last = self.frame_range(first, last)
        if self._images is not None:
            for number in range(first, last + 1):
                image = cv2.imread(self._images[number - 1], cv2.IMREAD_COLOR)
                if image is None:
                    raise VidmocapError(f"{self._images[number - 1]}: not a readable image")
                yield number, image
            return
        cap = cv2.VideoCapture(self.path)
        try:
            for _ in range(first - 1):  # grab without decoding: exact for any codec
                if not cap.grab():
                    raise VidmocapError(f"{self.path}: ends before frame {first}")
            for number in range(first, last + 1):
                ok, image = cap.read()
                if not ok:
                    raise VidmocapError(f"{self.path}: cannot decode frame {number}")
                yield number, image
        finally:
            cap.release()

    def read(self, number):
        """One frame as (H, W, 3) uint8 BGR."""
        return next(self.frames(number, number))[1]


def open_video(path, *, fps=None):
    """Open a clip for streaming; raises VidmocapError if it is missing or unreadable."""
    return VideoSource(path, fps=fps)
