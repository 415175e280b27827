"""Pictures of 2D tracks: the skeleton drawn over the clip's frames, as a movie or a contact sheet.

Bones are coloured by side (the person's left orange, right blue, the trunk and head white-ish);
joints by confidence (red at 0, yellow at 0.5, green at 1). An optional reference (for example
the ground truth) is drawn as thin magenta lines under the tracks. Frames are streamed from the
clip: the overlay movie never holds more than one frame, the contact sheet only its tiles.

The movie is H.264 (fourcc avc1: it plays in browsers and QuickTime) where OpenCV's FFmpeg has
an H.264 encoder; the opencv-python wheels have none, and there it is MPEG-4 Part 2 (mp4v), with
a one-line note saying so.
"""

import contextlib
import functools
import os
import sys
import tempfile

import cv2
import numpy as np

from .atomic import atomic_output, write_bytes
from ..errors import VidmocapError
from ..body import BONES, JOINT_INDEX, JOINTS
from .video import VideoSource, open_video

LEFT_BGR = (40, 140, 255)
RIGHT_BGR = (255, 150, 40)
CENTRE_BGR = (235, 235, 235)
REFERENCE_BGR = (255, 0, 255)
MISSING_BGR = (150, 150, 150)
_SHIFT = 4  # sub-pixel drawing: coordinates in 1/16 pixel
H264_FOURCC = "avc1"
FALLBACK_FOURCC = "mp4v"
_BONE_PAIRS = [(JOINT_INDEX[head], JOINT_INDEX[tail], name) for name, head, tail in BONES]


def bone_colour(bone_name):
    """BGR colour of a bone by side: names ending in _l / _r are the person's left / right."""
    if bone_name.endswith("_l"):
        return LEFT_BGR
    if bone_name.endswith("_r"):
        return RIGHT_BGR
    return CENTRE_BGR


def confidence_colour(confidence):
    """BGR colour for a confidence in [0, 1]: red -> yellow -> green (NaN: grey)."""
    if not np.isfinite(confidence):
        return MISSING_BGR
    c = float(np.clip(confidence, 0.0, 1.0))
    # red (0, 0, 255) -> yellow (0, 255, 255) over [0, 0.5],
    # yellow -> green (0, 200, 0) over [0.5, 1]
    if c <= 0.5:
        return (0, int(round(510 * c)), 255)
    return (0, int(round(255 - 110 * (c - 0.5))), int(round(255 * (2.0 - 2.0 * c))))


def _fixed(point):
    return (int(round(point[0] * (1 << _SHIFT))), int(round(point[1] * (1 << _SHIFT))))


def draw_skeleton(image, xy, confidence=None, *, reference=None, scale=None):
    """Draw one frame's skeleton onto ``image`` in place and return it.

    image: (H, W, 3) uint8 BGR; xy: (16, 2) float pixels (NaN rows are skipped);
    confidence: (16,) in [0, 1] or None (all 1); reference: (16, 2) pixels drawn thin
    underneath in magenta, or None; scale: line width factor (default from the image height).
    """
    h = image.shape[0]
    scale = scale or max(1.0, h / 540.0)
    bone_width = max(1, int(round(2 * scale)))
    radius = max(2, int(round(4 * scale)))
    if reference is not None:
        for a, b, _name in _BONE_PAIRS:
            if np.isfinite(reference[[a, b]]).all():
                cv2.line(image, _fixed(reference[a]), _fixed(reference[b]), REFERENCE_BGR,
                         max(1, bone_width // 2), cv2.LINE_AA, _SHIFT)
    for a, b, name in _BONE_PAIRS:
        if np.isfinite(xy[[a, b]]).all():
            cv2.line(image, _fixed(xy[a]), _fixed(xy[b]), bone_colour(name), bone_width,
                     cv2.LINE_AA, _SHIFT)
    conf = np.ones(len(JOINTS)) if confidence is None else np.asarray(confidence, np.float64)
    for j in range(len(JOINTS)):
        if np.isfinite(xy[j]).all():
            centre = _fixed(xy[j])
            cv2.circle(image, centre, radius << _SHIFT, confidence_colour(conf[j]), -1,
                       cv2.LINE_AA, _SHIFT)
            cv2.circle(image, centre, radius << _SHIFT, (20, 20, 20), 1, cv2.LINE_AA, _SHIFT)
    return image


def _label(image, text, *, scale=0.5):
    """White text on a dark box in the top-left corner."""
    (tw, th), base = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)
    cv2.rectangle(image, (0, 0), (tw + 8, th + base + 6), (0, 0, 0), -1)
    cv2.putText(image, text, (4, th + 3), cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), 1,
                cv2.LINE_AA)


def _as_source(source):
    return source if isinstance(source, VideoSource) else open_video(source)


def _tracked_frames(source, tracks):
    """Yield (row in tracks, frame number, image) for every frame of ``tracks``, streamed."""
    frames = np.asarray(tracks.frames, dtype=np.int64)
    if frames.size == 0:
        raise VidmocapError("overlay: the tracks hold no frames")
    if tuple(tracks.image_size) not in ((0, 0), tuple(source.size)):
        raise VidmocapError(f"{source.path}: the tracks are for a {tracks.image_size[0]}x"
                            f"{tracks.image_size[1]} image, the clip is "
                            f"{source.size[0]}x{source.size[1]}")
    row_of = {int(f): i for i, f in enumerate(frames)}
    for number, image in source.frames(int(frames.min()), int(frames.max())):
        if number in row_of:
            yield row_of[number], number, image


def fourcc_text(code):
    """The four characters of a fourcc number (cv2.CAP_PROP_FOURCC), e.g. "avc1"."""
    code = int(code)
    return "".join(chr((code >> (8 * k)) & 0xFF) for k in range(4))


@contextlib.contextmanager
def _opencv_silent():
    """OpenCV's log off for the block: trying a writer whose encoder is missing logs errors."""
    level = cv2.getLogLevel()
    cv2.setLogLevel(0)
    try:
        yield
    finally:
        cv2.setLogLevel(level)


@functools.lru_cache(maxsize=8)
def h264_available(size):
    """True when OpenCV's FFmpeg writes H.264 movies of ``size`` (W, H) pixels: an avc1 writer
    opens, takes two black frames, and the file reads back as H.264."""
    width, height = (int(v) for v in size)
    black = np.zeros((height, width, 3), np.uint8)
    with tempfile.TemporaryDirectory(prefix="vidmocap-h264-") as folder, _opencv_silent():
        path = os.path.join(folder, "probe.mp4")
        writer = cv2.VideoWriter(path, cv2.VideoWriter_fourcc(*H264_FOURCC), 30.0,
                                 (width, height))
        try:
            if not writer.isOpened():
                return False
            writer.write(black)
            writer.write(black)
        finally:
            writer.release()
        capture = cv2.VideoCapture(path)
        try:
            read, _image = capture.read()
            codec = fourcc_text(capture.get(cv2.CAP_PROP_FOURCC)).lower()
        finally:
            capture.release()
    return bool(read) and codec in ("avc1", "h264")


def _note_on_stderr(text):
    print(text, file=sys.stderr, flush=True)


def write_overlay_video(source, tracks, path, *, reference=None, fps=None, progress=None,
                        note=None):
    """Write an mp4 of the clip's frames with the tracked skeleton drawn on them; returns the
    fourcc written, H264_FOURCC or (where OpenCV's FFmpeg cannot write H.264) FALLBACK_FOURCC.

    source: VideoSource or a clip path; tracks: core.io.formats.Tracks; path: .mp4 to write
    (atomically: a temporary file renamed into place); reference: (F, 16, 2) pixels aligned with
    tracks.frames, drawn thin in magenta, or None; fps: default the clip's;
    progress: callable(done, total); note: callable(text) given one line when the movie falls
    back to mp4v (default: printed on stderr). Raises VidmocapError when no writer opens or
    the movie does not hold every frame.
    """
    source = _as_source(source)
    total = len(tracks.frames)
    size = tuple(int(v) for v in source.size)
    fourcc = H264_FOURCC if h264_available(size) else FALLBACK_FOURCC
    if fourcc == FALLBACK_FOURCC:
        (note or _note_on_stderr)(f"note: {path}: this OpenCV's FFmpeg has no H.264 encoder; "
                                  "writing MPEG-4 Part 2 (mp4v), which browsers and QuickTime "
                                  "may not play")
    with atomic_output(path, ".mp4") as tmp:
        with _opencv_silent():
            writer = cv2.VideoWriter(tmp, cv2.VideoWriter_fourcc(*fourcc),
                                     float(fps or source.fps), size)
        written = 0
        try:
            if not writer.isOpened():
                raise VidmocapError(f"{path}: OpenCV cannot write an {fourcc} movie here")
            for done, (row, number, image) in enumerate(_tracked_frames(source, tracks), start=1):
                draw_skeleton(image, tracks.xy[row], tracks.confidence[row],
                              reference=None if reference is None else reference[row])
                _label(image, f"frame {number}", scale=max(0.5, source.size[1] / 1080.0))
                writer.write(image)
                written = done
                if progress:
                    progress(done, total)
        finally:
            writer.release()
        capture = cv2.VideoCapture(tmp)
        try:
            held = int(capture.get(cv2.CAP_PROP_FRAME_COUNT)) if capture.isOpened() else 0
        finally:
            capture.release()
        if held != written:
            raise VidmocapError(f"{path}: OpenCV wrote {held} of the {written} frames "
                                f"({fourcc})")
    return fourcc


def contact_sheet_frames(frames, n):
    """Up to ``n`` frame numbers spread evenly over ``frames`` (first and last included)."""
    frames = np.asarray(frames, dtype=np.int64)
    picks = np.unique(np.round(np.linspace(0, frames.size - 1, min(n, frames.size))).astype(int))
    return frames[picks]


def subject_box(xy, image_size, *, aspect, margin=0.25):
    """(x0, y0, x1, y1) int pixels: a box of the given width/height ``aspect`` around the joints.

    xy: (..., 16, 2) pixels (NaN ignored); the box spans the 2nd-98th percentiles of the joints
    (a few wild points do not blow it up), grown by ``margin`` on each side, widened or heightened
    to ``aspect``, and kept inside the W x H image (the whole image when it does not fit).
    """
    w, h = image_size
    pts = np.asarray(xy, np.float64).reshape(-1, 2)
    pts = pts[np.isfinite(pts).all(axis=1)]
    if pts.size == 0:
        return 0, 0, w, h
    lo = np.percentile(pts, 2, axis=0)
    hi = np.percentile(pts, 98, axis=0)
    centre = (lo + hi) / 2.0
    size = (hi - lo) * (1.0 + 2.0 * margin) + 8.0
    # grow the short side to the aspect: width = max(width, aspect * height)
    bw = max(size[0], aspect * size[1])
    bh = bw / aspect
    if bw >= w or bh >= h:
        return 0, 0, w, h
    x0 = int(round(np.clip(centre[0] - bw / 2.0, 0, w - bw)))
    y0 = int(round(np.clip(centre[1] - bh / 2.0, 0, h - bh)))
    return x0, y0, x0 + int(round(bw)), y0 + int(round(bh))


def write_contact_sheet(source, tracks, path, *, n=12, columns=4, tile_width=320, reference=None,
                        zoom=True):
    """Write a PNG grid of ``n`` frames spread over the tracks, each with its overlay and number.

    source: VideoSource or a clip path; tracks: Tracks; path: .png to write (atomically);
    columns: tiles per row; tile_width: pixels per tile; reference: (F, 16, 2) or None;
    zoom: crop every tile to the same box around the subject (``subject_box`` of the tracks
    over the whole run), else show whole frames. Returns the frame numbers shown.
    """
    source = _as_source(source)
    chosen = set(int(f) for f in contact_sheet_frames(tracks.frames, n))
    w, h = source.size
    box = subject_box(tracks.xy, source.size, aspect=w / h) if zoom else (0, 0, w, h)
    tile_height = int(round(tile_width * h / w))
    tiles = []
    for row, number, image in _tracked_frames(source, tracks):
        if number not in chosen:
            continue
        # draw at full size so line widths follow the clip, then shrink to the tile
        crop_width = box[2] - box[0]
        draw_skeleton(image, tracks.xy[row], tracks.confidence[row],
                      reference=None if reference is None else reference[row],
                      scale=max(0.5, crop_width / tile_width * 0.8))
        tile = cv2.resize(image[box[1]:box[3], box[0]:box[2]], (tile_width, tile_height),
                          interpolation=cv2.INTER_AREA)
        _label(tile, f"frame {number}")
        tiles.append(tile)
    rows = -(-len(tiles) // columns)
    sheet = np.full((rows * tile_height + (rows + 1) * 4, columns * tile_width + (columns + 1) * 4,
                     3), 32, dtype=np.uint8)
    for k, tile in enumerate(tiles):
        r, c = divmod(k, columns)
        y, x = 4 + r * (tile_height + 4), 4 + c * (tile_width + 4)
        sheet[y:y + tile_height, x:x + tile_width] = tile
    write_png(path, sheet, "contact sheet")
    return sorted(chosen)


def write_png(path, image, what):
    """Encode (H, W, 3) uint8 BGR ``image`` as PNG and write it to ``path`` atomically."""
    ok, data = cv2.imencode(".png", image)
    if not ok:
        raise VidmocapError(f"{path}: cannot encode the {what}")
    write_bytes(path, data.tobytes())
