"""Readers and writers of the project's JSON files (formats as in ../shared/bench/README.md).

markers.json   {"image_size": [W, H], "frame": 1, "joints": {"head_top": [x, y], ...}}
tracks.json    {"image_size": [W, H], "fps": 30, "frames": [1, ..., N],
                "joints": {name: {"xy": [[x, y], ...], "confidence": [c, ...]}},
                optional, written by the fused tracker (core.fusion):
                "model_presence": [p or null, ...],      the landmark model's pose presence
                                                         per frame (null: not run there)
                "model_3d": {"units": "m", "joints": {name: [[X, Y, Z] or null, ...]}}}
                                                         the model's 3D of our 16 joints per
                                                         frame: hips-centred metres, x right,
                                                         y down, z away from the camera, sides
                                                         as in "joints" (null: no model there)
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
from .errors import VidmocapError
from .skeleton import JOINTS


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
    not run); model_xyz: (F, 16, 3) float64 or None, the model's 3D of our joints in metres,
    hips-centred, image axes (x right, y down, z away from the camera), NaN where absent.
    """
    image_size: tuple
    fps: float
    frames: np.ndarray
    xy: np.ndarray
    confidence: np.ndarray
    model_presence: np.ndarray = None
    model_xyz: np.ndarray = None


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


def _point(value, path, joint):
    ok = (isinstance(value, (list, tuple)) and len(value) == 2
          and all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                  for v in value))
    if not ok:
        raise VidmocapError(f"{path}: joint {joint!r} is not an [x, y] pair of numbers")
    return float(value[0]), float(value[1])


def _image_size(data, path):
    size = data.get("image_size")
    if (not isinstance(size, (list, tuple)) or len(size) != 2
            or not all(isinstance(v, int) and v > 0 for v in size)):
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
    if not isinstance(frame, int) or isinstance(frame, bool) or frame < 1:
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
    return data


def _model_fields(data, path, n):
    """The optional model_presence (n,) and model_3d (n, 16, 3) of a tracks file, or None."""
    presence = xyz = None
    if "model_presence" in data:
        values = data["model_presence"]
        try:
            presence = np.array([np.nan if v is None else v for v in values], dtype=np.float64)
        except (TypeError, ValueError):
            raise VidmocapError(f"{path}: 'model_presence' must be numbers or null") from None
        if presence.shape != (n,):
            raise VidmocapError(f"{path}: 'model_presence' has {presence.size} values for {n} "
                                "frames")
    if "model_3d" in data:
        joints = data["model_3d"].get("joints") if isinstance(data["model_3d"], dict) else None
        if not isinstance(joints, dict):
            raise VidmocapError(f"{path}: 'model_3d' needs 'joints'")
        xyz = np.full((n, len(JOINTS), 3), np.nan)
        for i, name in enumerate(JOINTS):
            points = joints.get(name)
            if points is None:
                raise VidmocapError(f"{path}: 'model_3d' joint {name!r} is missing")
            try:
                arr = np.array([[np.nan] * 3 if p is None else p for p in points], np.float64)
            except (TypeError, ValueError):
                raise VidmocapError(f"{path}: 'model_3d' joint {name!r} is malformed") from None
            if arr.shape != (n, 3):
                raise VidmocapError(f"{path}: 'model_3d' joint {name!r} has {len(arr)} points "
                                    f"for {n} frames")
            xyz[:, i] = arr
    return presence, xyz


def write_tracks(path, tracks):
    write_json(path, tracks_to_dict(tracks))


def read_tracks(path):
    """Read a tracks.json; returns Tracks. Raises VidmocapError naming the file and joint."""
    data = load_json(path, "tracks")
    if not isinstance(data, dict) or not isinstance(data.get("joints"), dict) or "frames" not in data:
        raise VidmocapError(f"{path}: not a tracks file (needs 'frames' and 'joints')")
    frames = np.asarray(data["frames"])
    if frames.ndim != 1 or frames.size == 0 or frames.dtype.kind not in "iu":
        raise VidmocapError(f"{path}: 'frames' must be a non-empty list of frame numbers")
    if np.any(np.diff(frames) <= 0):
        raise VidmocapError(f"{path}: 'frames' must be increasing, without repeats")
    n = frames.size
    xy = np.empty((n, len(JOINTS), 2))
    conf = np.ones((n, len(JOINTS)))
    for i, name in enumerate(JOINTS):
        entry = data["joints"].get(name)
        if entry is None:
            raise VidmocapError(f"{path}: joint {name!r} is missing")
        points = entry.get("xy") if isinstance(entry, dict) else entry
        try:
            arr = np.array([[np.nan, np.nan] if p is None else p for p in points], dtype=np.float64)
        except (TypeError, ValueError):
            raise VidmocapError(f"{path}: joint {name!r} has malformed 'xy'") from None
        if arr.shape != (n, 2):
            raise VidmocapError(f"{path}: joint {name!r} has {len(arr)} points for {n} frames")
        xy[:, i] = arr
        if isinstance(entry, dict) and "confidence" in entry:
            try:
                c = np.asarray(entry["confidence"], dtype=np.float64)
            except (TypeError, ValueError):
                raise VidmocapError(f"{path}: joint {name!r} has a confidence that is not a number") from None
            if c.shape != (n,):
                raise VidmocapError(f"{path}: joint {name!r} has {c.size} confidences for {n} frames")
            if not np.all((c >= 0) & (c <= 1)):
                raise VidmocapError(f"{path}: joint {name!r} has a confidence outside [0, 1]")
            conf[:, i] = c
    size = _image_size(data, path) if "image_size" in data else (0, 0)
    presence, xyz = _model_fields(data, path, n)
    return Tracks(image_size=size, fps=float(data.get("fps", 30.0)), frames=frames.astype(np.int64),
                  xy=xy, confidence=conf, model_presence=presence, model_xyz=xyz)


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
    try:
        frames = np.asarray(data["frames"], dtype=np.int64)
    except (KeyError, TypeError, ValueError):
        raise VidmocapError(f"{path}: 'frames' must be a list of frame numbers") from None
    xyz = np.empty((frames.size, len(JOINTS), 3))
    for i, name in enumerate(JOINTS):
        if name not in data["joints"]:
            raise VidmocapError(f"{path}: joint {name!r} is missing")
        try:
            arr = np.asarray(data["joints"][name], dtype=np.float64)
        except (TypeError, ValueError):
            raise VidmocapError(f"{path}: joint {name!r} has coordinates that are not numbers") from None
        if arr.shape != (frames.size, 3):
            raise VidmocapError(f"{path}: joint {name!r} has the wrong shape {arr.shape}")
        xyz[:, i] = arr
    cam = data["camera"]
    if not isinstance(cam, dict) or "focal_px" not in cam or "principal_point" not in cam:
        raise VidmocapError(f"{path}: 'camera' needs 'focal_px' and 'principal_point'")
    extra = {k: v for k, v in data.items() if k not in ("frames", "units", "camera", "joints")}
    return Skeleton3D(frames=frames, xyz=xyz, focal_px=float(cam["focal_px"]),
                      principal_point=np.asarray(cam["principal_point"], dtype=np.float64),
                      extra=extra)
