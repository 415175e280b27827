"""What the commands of ``python -m core`` share: the checks of options and output paths made
before any work, the frame range, the clip and marker inputs of tracking, and the summary a
command prints when it is done.

Every check raises VidmocapError with one line naming the option or file; none writes anything.
"""

import math
import os
import tempfile

from ..errors import VidmocapError
from ..tracks.options import DETECTORS

FRAMES_HELP = ("frame range A:B, 1-based and inclusive, either end may be left out (A:, :B); "
               "tracking starts on frame A, so the markers must be marked on frame A "
               "(markers.json's 'frame'); A defaults to the markers' frame, B to the clip's last")
CLIP_HELP = ("movie file, folder of images, image pattern (frames/%%05d.png) or the first image "
             "of a numbered sequence (frames/00001.png: it is frame 1, and the sequence runs "
             "through 00002.png, ... to the first number missing, as in Blender's Clip Editor)")


def parse_frame_range(text):
    """'A:B' (either side may be empty) -> (A or None, B or None); raises VidmocapError."""
    first, sep, last = text.partition(":")
    try:
        if not sep:
            raise ValueError
        a = int(first) if first.strip() else None
        b = int(last) if last.strip() else None
    except ValueError:
        raise VidmocapError(f"--frames {text!r}: expected A:B, e.g. 1:120") from None
    if (a is not None and a < 1) or (b is not None and b < 1):
        raise VidmocapError(f"--frames {text}: frames are numbered from 1")
    if a is not None and b is not None and a > b:
        raise VidmocapError(f"--frames {text}: the frame range is empty")
    return a, b


def check_positive(value, option, unit):
    """Raise VidmocapError unless ``value`` (None: not given) is a finite positive number."""
    if value is not None and not (math.isfinite(value) and value > 0):
        raise VidmocapError(f"{option} {value}: the {unit} must be a positive number")


def _nearest_existing(folder):
    """The folder itself or its nearest ancestor that exists."""
    while not os.path.lexists(folder):
        parent = os.path.dirname(folder)
        if parent == folder:
            break
        folder = parent
    return folder


def _check_can_create_in(folder, path):
    """Raise VidmocapError unless files and folders can be made in the existing ``folder``
    (tried with a temporary file, removed at once), naming ``path`` in the message."""
    if not os.path.isdir(folder):
        raise VidmocapError(f"{path}: cannot write ({folder} is not a folder)")
    try:
        fd, probe = tempfile.mkstemp(prefix=".tmp-probe-", dir=folder)
    except OSError as err:
        raise VidmocapError(f"{path}: cannot write in {folder} ({err.strerror})") from None
    os.close(fd)
    os.unlink(probe)


def check_output_file(path, option):
    """Raise VidmocapError unless the file ``path`` (given with ``option``) can be written:
    not a folder, and its folder exists or can be made. Nothing is created."""
    if not path:
        raise VidmocapError(f"{option}: an empty path")
    if os.path.isdir(path):
        raise VidmocapError(f"{path}: {option} names a folder, not a file")
    folder = os.path.dirname(os.path.abspath(path))
    _check_can_create_in(_nearest_existing(folder), path)


def check_output_folder(path, option):
    """Raise VidmocapError unless the folder ``path`` (given with ``option``) exists and takes
    new files, or can be made. Nothing is created."""
    if not path:
        raise VidmocapError(f"{option}: an empty path")
    absolute = os.path.abspath(path)
    if os.path.lexists(absolute) and not os.path.isdir(absolute):
        raise VidmocapError(f"{path}: {option} names a file, not a folder")
    _check_can_create_in(_nearest_existing(absolute), path)


def make_output_folder(path):
    """Create the output folder ``path`` (and its parents) if needed; VidmocapError on failure."""
    try:
        os.makedirs(path, exist_ok=True)
    except OSError as err:
        raise VidmocapError(f"{path}: cannot create the output folder ({err.strerror})") from None


def open_track_inputs(clip, markers_path, frames, keyframes_path=None):
    """Read everything tracking needs and check it against the clip, before any tracking.

    frames: (A or None, B or None) from ``parse_frame_range``. Returns (source, markers,
    first, last, keyframes): core.io.video.VideoSource, core.io.formats.Markers, the 1-based
    inclusive range to track, {frame: {joint: (x, y)}} or None.
    """
    from ..io.formats import check_inside, check_marker_image_size, read_keyframes, read_markers
    from ..io.video import open_video

    markers = read_markers(markers_path)
    keyframes = read_keyframes(keyframes_path) if keyframes_path else None
    source = open_video(clip)
    check_marker_image_size(markers, source.size, markers_path)
    first, last = frames
    first, last = source.frame_range(first if first is not None else markers.frame, last)
    if markers.frame != first:
        raise VidmocapError(f"{markers_path}: marked on frame {markers.frame}, but tracking "
                            f"starts on frame {first} (--frames A:B must start on the markers' "
                            "frame)")
    if first == last:
        raise VidmocapError(f"{source.path}: frames {first}:{last} are one frame; tracking needs "
                            "at least two")
    for frame, points in (keyframes or {}).items():
        check_inside(points, source.size, keyframes_path, frame)
    return source, markers, first, last, keyframes


def focal_origin(focal, args):
    """Where the focal length came from, in words: the options that gave it, or how the solve
    estimated it (skeleton.extra["focal"]["source"])."""
    if focal["source"] != "given":
        return focal["source"]
    if getattr(args, "focal_px", None) is not None:
        return f"given (--focal-px {args.focal_px:g})"
    return f"given (--focal-mm {args.focal_mm:g} on a --sensor-mm {args.sensor_mm:g} sensor)"


def print_summary(command, files, tracks, *, focal_line=None):
    """The closing lines of a command on stdout: the files written, the frames, the share of
    joint-frames below the tracker's lost-confidence floor (core.io.formats.LOST_BELOW) and, after a
    solve, the focal length used and where it came from.

    files: [path, ...] in the order written; tracks: core.io.formats.Tracks; focal_line: str or None.
    """
    from ..io.formats import lost_joint_frames

    frames = tracks.frames
    lost, total, floor = lost_joint_frames(tracks)
    print(f"{command}: wrote {', '.join(str(f) for f in files)}")
    print(f"  frames {int(frames[0])}-{int(frames[-1])} ({len(frames)} frames, "
          f"{tracks.fps:g} fps)")
    print(f"  joint-frames below confidence {floor:g}: {lost} of {total} "
          f"({100.0 * lost / max(total, 1):.1f} %)")
    if focal_line:
        print(f"  focal length {focal_line}")


def add_detector_argument(parser):
    """The `--detector on|fast|off` option of track, run and batch
    (core.tracks.tracker.make_run)."""
    parser.add_argument("--detector", choices=DETECTORS, default="on",
                        help="on: fuse the landmark model, run on every frame, with the paper's "
                             "tracker (needs `python -m core model fetch` once); fast: the model "
                             "on every other frame (about 1.4x faster, a little less accurate on "
                             "fast motion and with people crossing); off: the paper's tracker "
                             "alone")
