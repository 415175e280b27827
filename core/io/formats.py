"""Readers and writers of the project's JSON files (formats as in ../shared/bench/README.md).

markers.json   {"image_size": [W, H], "frame": 1, "joints": {"head_top": [x, y], ...}}
tracks.json    {"image_size": [W, H], "fps": 30, "frames": [1, ..., N],
                "joints": {name: {"xy": [[x, y], ...], "confidence": [c, ...]}},
                optional, written by the fused tracker (core.tracks.fusion):
                "model_presence": [p or null, ...],      the landmark model's pose presence
                                                         per frame (null: not run there; on a
                                                         frame it skipped, the lower of the
                                                         frames either side)
                "model_3d": {"units": "m", "joints": {name: [[X, Y, Z] or null, ...]}},
                                                         the model's 3D of our 16 joints per
                                                         frame: hips-centred metres, x right,
                                                         y down, z away from the camera, sides
                                                         as in "joints" (null: no model there;
                                                         on a frame it skipped, halfway between
                                                         the frames either side)
                optional, written by both trackers:
                "point_error": e}                        the tracker's expected error of a
                                                         point, per coordinate, as a share of
                                                         the torso's image length (neck to
                                                         pelvis); absent: the points are exact
skeleton.json  {"frames": [...], "units": "m", "camera": {"focal_px": f, "principal_point": [cx, cy]},
                "joints": {name: [[X, Y, Z], ...]}}

Pixels: x right, y down, the centre of the top-left pixel is (0, 0). Camera space: metres,
x right, y down, z forward. Frames are 1-based. Every reader raises VidmocapError with a one-line
message naming the file and the problem; every writer writes atomically (a temporary file renamed
into place), so a failure never leaves half a file behind.
"""

import json
import math
from dataclasses import dataclass, field

import numpy as np

from .atomic import write_json
from ..errors import VidmocapError
from ..body import JOINTS


@dataclass
class Markers:
    """Joint positions an artist marked on one frame.

    image_size: (W, H) int, pixels; frame: 1-based frame number;
    xy: (16, 2) float64, pixels, rows in ``JOINTS`` order.
    """
    image_size: tuple
    frame: int
    xy: np.ndarray

    def as_dict(self):
        return {name: self.xy[i].tolist() for i, name in enumerate(JOINTS)}


@dataclass
class Tracks:
    """2D joint tracks over a run of frames.

    frames: (F,) int64, 1-based frame numbers; xy: (F, 16, 2) float64, pixels;
    confidence: (F, 16) float64 in [0, 1]; image_size: (W, H); fps: float;
    model_presence: (F,) float64 or None, the landmark model's pose presence (NaN where it was
    not run; on a frame the fused tracker skipped, the lower of the frames either side);
    model_xyz: (F, 16, 3) float64 or None, the model's 3D of our joints in metres, hips-centred,
    image axes (x right, y down, z away from the camera), NaN where absent (halfway between the
    frames either side on a frame the fused tracker skipped);
    point_error: float in [0, 1) or None, the tracker's expected error of a point, per
    coordinate, as a share of the torso's image length (None: exact points, such as true 2D).
    """
    image_size: tuple
    fps: float
    frames: np.ndarray
    xy: np.ndarray
    confidence: np.ndarray
    model_presence: np.ndarray = None
    model_xyz: np.ndarray = None
    point_error: float = None


# The largest frame number and image side a file may give (beyond them a number is a mistake,
# and frame numbers stay well inside int64).
MAX_FRAME = 10**9
MAX_IMAGE_SIDE = 10**6

# A joint-frame whose tracking confidence is below this counts as lost: the tracker did not hold
# the joint there (Blender's Disable Below starts at it).
LOST_BELOW = 0.3


def lost_joint_frames(tracks, below=LOST_BELOW):
    """(lost, total, below): how many of the tracks' joint-frames have a confidence under
    ``below`` (or none at all: NaN), out of frames x 16."""
    conf = np.asarray(tracks.confidence, dtype=np.float64)
    lost = int(np.count_nonzero(~(conf >= below)))
    return lost, int(conf.size), below


@dataclass
class Skeleton3D:
    """3D joints in camera space over a run of frames.

    frames: (F,) int64; xyz: (F, 16, 3) float64, metres, camera space (x right, y down, z forward);
    focal_px: float, pixels; principal_point: (2,) float64, pixels; extra: more keys for the file
    (the world frame, the bone lengths, ...), written as they are.
    """
    frames: np.ndarray
    xyz: np.ndarray
    focal_px: float
    principal_point: np.ndarray
    extra: dict = field(default_factory=dict)


def load_json(path, what):
    """Parse a JSON file; a missing, unreadable or malformed one is a VidmocapError naming it
    (``what`` names the kind of file in the message)."""
    try:
        with open(path, encoding="utf-8") as f:
            return json.load(f)
    except FileNotFoundError:
        raise VidmocapError(f"{path}: no such {what} file") from None
    except (OSError, UnicodeDecodeError) as err:
        raise VidmocapError(f"{path}: cannot read the {what} file ({err})") from None
    except json.JSONDecodeError as err:
        raise VidmocapError(f"{path}: not JSON ({err.msg} at line {err.lineno})") from None


def _is_number(value, *, nan=False):
    """A JSON number (not a bool) that is finite as a float (NaN too when ``nan``)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return False
    try:
        number = float(value)
    except OverflowError:  # an integer beyond the float range
        return False
    return math.isfinite(number) or (nan and math.isnan(number))


def _numbers(value, shape, *, nan=False):
    """``value`` as a float64 array of ``shape`` when it is nested lists of exactly that shape
    holding numbers (``_is_number``); None otherwise."""
    def fits(v, dims):
        if not dims:
            return _is_number(v, nan=nan)
        return isinstance(v, list) and len(v) == dims[0] and all(fits(x, dims[1:]) for x in v)
    return np.array(value, dtype=np.float64).reshape(shape) if fits(value, shape) else None


def _frame_numbers(value, path):
    """'frames': a non-empty increasing list of frame numbers from 1 -> (F,) int64."""
    if (not isinstance(value, list) or not value
            or not all(isinstance(f, int) and not isinstance(f, bool) and 1 <= f <= MAX_FRAME
                       for f in value)):
        raise VidmocapError(f"{path}: 'frames' must be a non-empty list of frame numbers from 1")
    frames = np.array(value, dtype=np.int64)
    if np.any(np.diff(frames) <= 0):
        raise VidmocapError(f"{path}: 'frames' must be increasing, without repeats")
    return frames


def _point(value, path, joint):
    if not (isinstance(value, (list, tuple)) and len(value) == 2
            and all(_is_number(v) for v in value)):
        raise VidmocapError(f"{path}: joint {joint!r} is not an [x, y] pair of numbers")
    return float(value[0]), float(value[1])


def _image_size(data, path):
    size = data.get("image_size")
    if (not isinstance(size, (list, tuple)) or len(size) != 2
            or not all(isinstance(v, int) and not isinstance(v, bool) and 0 < v <= MAX_IMAGE_SIDE
                       for v in size)):
        raise VidmocapError(f"{path}: 'image_size' must be [width, height] in pixels")
    return int(size[0]), int(size[1])


def parse_joint_points(joints, path, *, require_all):
    """Check a {joint: [x, y]} mapping; return {joint: (x, y)} (floats, pixels).

    Raises VidmocapError naming the file and joint for an unknown joint, a missing one
    (when ``require_all``) or a value that is not a pair of finite numbers.
    """
    if not isinstance(joints, dict):
        raise VidmocapError(f"{path}: 'joints' must map joint names to [x, y]")
    unknown = [name for name in joints if name not in JOINTS]
    if unknown:
        raise VidmocapError(f"{path}: unknown joint {unknown[0]!r} (joints are: {', '.join(JOINTS)})")
    if require_all:
        missing = [name for name in JOINTS if name not in joints]
        if missing:
            raise VidmocapError(f"{path}: joint {missing[0]!r} is missing")
    return {name: _point(value, path, name) for name, value in joints.items()}


def check_marker_image_size(markers, image_size, path):
    """Raise VidmocapError if ``markers`` were marked on an image of another size than (W, H)."""
    if tuple(markers.image_size) != tuple(image_size):
        raise VidmocapError(f"{path}: image_size {markers.image_size[0]}x{markers.image_size[1]} "
                            f"does not match the clip's {image_size[0]}x{image_size[1]}")


def check_inside(points, image_size, path, frame):
    """Raise VidmocapError if any (x, y) of {joint: (x, y)} lies outside a W x H image."""
    w, h = image_size
    for name, (x, y) in points.items():
        if not (-0.5 <= x <= w - 0.5 and -0.5 <= y <= h - 0.5):
            raise VidmocapError(
                f"{path}: joint {name!r} at ({x:.1f}, {y:.1f}) on frame {frame} is outside the "
                f"{w}x{h} image")


def _parse_marker_set(data, path, *, require_all):
    if not isinstance(data, dict) or "joints" not in data or "image_size" not in data:
        raise VidmocapError(f"{path}: not a marker file (needs 'image_size', 'frame' and 'joints')")
    size = _image_size(data, path)
    frame = data.get("frame", 1)
    if not isinstance(frame, int) or isinstance(frame, bool) or not 1 <= frame <= MAX_FRAME:
        raise VidmocapError(f"{path}: 'frame' must be a frame number from 1")
    points = parse_joint_points(data["joints"], path, require_all=require_all)
    check_inside(points, size, path, frame)
    return size, frame, points


def read_markers(path):
    """Read a markers.json with all 16 joints; returns Markers."""
    size, frame, points = _parse_marker_set(load_json(path, "marker"), path, require_all=True)
    xy = np.array([points[name] for name in JOINTS], dtype=np.float64)
    return Markers(image_size=size, frame=frame, xy=xy)


def read_keyframes(path):
    """Read artist corrections on later frames: {frame: {joint: (x, y)}}, any subset of joints.

    Accepted forms: one marker set (as markers.json, any subset of joints), a list of them, or
    {"image_size": [W, H], "keyframes": [{"frame": F, "joints": {...}}, ...]}.
    """
    data = load_json(path, "keyframe")
    if isinstance(data, dict) and "keyframes" in data:
        size = data.get("image_size")
        sets = [dict(item, image_size=size) if isinstance(item, dict) else item
                for item in data["keyframes"]] if isinstance(data["keyframes"], list) else None
    elif isinstance(data, list):
        sets = data
    else:
        sets = [data]
    if sets is None:
        raise VidmocapError(f"{path}: 'keyframes' must be a list of marker sets")
    out = {}
    for item in sets:
        _size, frame, points = _parse_marker_set(item, path, require_all=False)
        out.setdefault(frame, {}).update(points)
    return out


def write_markers(path, markers):
    write_json(path, {"image_size": list(markers.image_size), "frame": int(markers.frame),
                              "joints": markers.as_dict()})


def tracks_to_dict(tracks):
    joints = {}
    for i, name in enumerate(JOINTS):
        joints[name] = {"xy": np.round(tracks.xy[:, i], 3).tolist(),
                        "confidence": np.round(tracks.confidence[:, i], 4).tolist()}
    data = {"image_size": list(tracks.image_size), "fps": float(tracks.fps),
            "frames": [int(f) for f in tracks.frames], "joints": joints}
    if tracks.model_presence is not None:
        data["model_presence"] = [None if not np.isfinite(p) else round(float(p), 4)
                                  for p in tracks.model_presence]
    if tracks.model_xyz is not None:
        data["model_3d"] = {"units": "m", "joints": {
            name: [None if not np.all(np.isfinite(p)) else np.round(p, 4).tolist()
                   for p in tracks.model_xyz[:, i]] for i, name in enumerate(JOINTS)}}
    if tracks.point_error is not None:
        data["point_error"] = round(float(tracks.point_error), 4)
    return data


def _model_fields(data, path, n):
    """The optional model_presence (n,) and model_3d (n, 16, 3) of a tracks file, or None;
    null stands for a frame the model was not run on (NaN)."""
    presence = xyz = None
    if "model_presence" in data:
        values = data["model_presence"]
        if not isinstance(values, list) or len(values) != n:
            raise VidmocapError(f"{path}: 'model_presence' must be a list of {n} numbers or null")
        presence = _numbers([math.nan if v is None else v for v in values], (n,), nan=True)
        if presence is None or not np.all(np.isnan(presence) | ((presence >= 0) & (presence <= 1))):
            raise VidmocapError(f"{path}: 'model_presence' must be numbers in [0, 1] or null")
    if "model_3d" in data:
        joints = data["model_3d"].get("joints") if isinstance(data["model_3d"], dict) else None
        if not isinstance(joints, dict):
            raise VidmocapError(f"{path}: 'model_3d' needs 'joints'")
        xyz = np.full((n, len(JOINTS), 3), np.nan)
        for i, name in enumerate(JOINTS):
            points = joints.get(name)
            if not isinstance(points, list):
                raise VidmocapError(f"{path}: 'model_3d' joint {name!r} is missing")
            if len(points) != n:
                raise VidmocapError(f"{path}: 'model_3d' joint {name!r} has {len(points)} points "
                                    f"for {n} frames")
            arr = _numbers([[math.nan] * 3 if p is None else p for p in points], (n, 3), nan=True)
            if arr is None:
                raise VidmocapError(f"{path}: 'model_3d' joint {name!r} is malformed")
            xyz[:, i] = arr
    return presence, xyz


def write_tracks(path, tracks):
    write_json(path, tracks_to_dict(tracks))


def read_tracks(path):
    """Read a tracks.json; returns Tracks. Raises VidmocapError naming the file and joint.

    A point may be null (or NaN): the joint has no position on that frame."""
    data = load_json(path, "tracks")
    if not isinstance(data, dict) or not isinstance(data.get("joints"), dict) or "frames" not in data:
        raise VidmocapError(f"{path}: not a tracks file (needs 'frames' and 'joints')")
    frames = _frame_numbers(data["frames"], path)
    n = frames.size
    xy = np.empty((n, len(JOINTS), 2))
    conf = np.ones((n, len(JOINTS)))
    for i, name in enumerate(JOINTS):
        entry = data["joints"].get(name)
        if entry is None:
            raise VidmocapError(f"{path}: joint {name!r} is missing")
        points = entry.get("xy") if isinstance(entry, dict) else entry
        if not isinstance(points, list):
            raise VidmocapError(f"{path}: joint {name!r} has malformed 'xy'")
        if len(points) != n:
            raise VidmocapError(f"{path}: joint {name!r} has {len(points)} points for {n} frames")
        arr = _numbers([[math.nan, math.nan] if p is None else p for p in points], (n, 2),
                       nan=True)
        if arr is None:
            raise VidmocapError(f"{path}: joint {name!r} has malformed 'xy' (each point is "
                                "[x, y] or null)")
        xy[:, i] = arr
        if isinstance(entry, dict) and "confidence" in entry:
            c = entry["confidence"]
            if not isinstance(c, list):
                raise VidmocapError(f"{path}: joint {name!r} has a 'confidence' that is not a "
                                    "list of numbers")
            if len(c) != n:
                raise VidmocapError(f"{path}: joint {name!r} has {len(c)} confidences for {n} "
                                    "frames")
            c = _numbers(c, (n,))
            if c is None:
                raise VidmocapError(f"{path}: joint {name!r} has a confidence that is not a number")
            if not np.all((c >= 0) & (c <= 1)):
                raise VidmocapError(f"{path}: joint {name!r} has a confidence outside [0, 1]")
            conf[:, i] = c
    size = _image_size(data, path) if "image_size" in data else (0, 0)
    fps = data.get("fps", 30.0)
    if not (_is_number(fps) and fps > 0):
        raise VidmocapError(f"{path}: 'fps' must be a positive number")
    presence, xyz = _model_fields(data, path, n)
    point_error = data.get("point_error")
    if point_error is not None and not (_is_number(point_error) and 0 <= point_error < 1):
        raise VidmocapError(f"{path}: 'point_error' must be a number in [0, 1)")
    return Tracks(image_size=size, fps=float(fps), frames=frames.astype(np.int64), xy=xy,
                  confidence=conf, model_presence=presence, model_xyz=xyz,
                  point_error=None if point_error is None else float(point_error))


def skeleton_to_dict(skeleton):
    joints = {name: np.round(skeleton.xyz[:, i], 5).tolist() for i, name in enumerate(JOINTS)}
    data = {"frames": [int(f) for f in skeleton.frames], "units": "m",
            "camera": {"focal_px": float(skeleton.focal_px),
                       "principal_point": [float(v) for v in skeleton.principal_point]},
            "joints": joints}
    data.update(skeleton.extra)
    return data


def write_skeleton(path, skeleton):
    write_json(path, skeleton_to_dict(skeleton))


def read_skeleton(path):
    """Read a skeleton.json; returns Skeleton3D (keys beyond the format go to ``extra``)."""
    data = load_json(path, "skeleton")
    if not isinstance(data, dict) or not isinstance(data.get("joints"), dict) or "camera" not in data:
        raise VidmocapError(f"{path}: not a skeleton file (needs 'frames', 'camera' and 'joints')")
    frames = _frame_numbers(data.get("frames"), path)
    xyz = np.empty((frames.size, len(JOINTS), 3))
    for i, name in enumerate(JOINTS):
        if name not in data["joints"]:
            raise VidmocapError(f"{path}: joint {name!r} is missing")
        arr = _numbers(data["joints"][name], (frames.size, 3))
        if arr is None:
            raise VidmocapError(f"{path}: joint {name!r} needs one [X, Y, Z] of finite numbers "
                                f"per frame ({frames.size})")
        xyz[:, i] = arr
    cam = data["camera"]
    if not isinstance(cam, dict) or "focal_px" not in cam or "principal_point" not in cam:
        raise VidmocapError(f"{path}: 'camera' needs 'focal_px' and 'principal_point'")
    if not (_is_number(cam["focal_px"]) and cam["focal_px"] > 0):
        raise VidmocapError(f"{path}: the camera's 'focal_px' must be a positive number")
    principal_point = _numbers(cam["principal_point"], (2,))
    if principal_point is None:
        raise VidmocapError(f"{path}: the camera's 'principal_point' must be [x, y] in pixels")
    extra = {k: v for k, v in data.items() if k not in ("frames", "units", "camera", "joints")}
    return Skeleton3D(frames=frames, xyz=xyz, focal_px=float(cam["focal_px"]),
                      principal_point=principal_point, extra=extra)
