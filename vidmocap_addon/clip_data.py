"""Markers on the clip's tracks <-> the core's Markers / Tracks.

One tracking track per joint, named after the joint (``core.body.JOINTS``), on the clip's camera
tracking object. Coordinates: a Blender marker's ``co`` is normalised, origin at the bottom-left
corner of the image, y up; the core works in pixels, x right, y down, with (0, 0) the centre of the
top-left pixel:  x_px = co_x * W - 0.5,  y_px = (1 - co_y) * H - 0.5.
Frames: markers carry clip frames; the core numbers the video's frames from 1; video frame =
clip frame + ``clip.frame_offset``.

Which markers mean what:
- keyed marker (``is_keyed``): placed or moved by the artist; the first frame where all 16 joints
  are keyed starts tracking, keyed markers on later frames are corrections (the core's keyframes),
  disabled or not (dragging a lost marker keys it), and Track Joints enables them;
- tracked marker (not keyed): written by Track Joints; disabled (``mute``) where the tracker's
  confidence fell below the clip's ``lost_below`` (it lost the joint there).
The confidence of each tracked joint-frame is kept in ``clip.vidmocap.track_state``.
"""

import json
import math
import os

import bpy
import numpy as np

from .core_access import core_module, skeleton_model, vidmocap_error

PATTERN_HALF_HEIGHT = 0.02  # half the side of a joint marker's pattern square, image heights
SIDE_COLORS = {"l": (0.25, 0.55, 1.0), "r": (1.0, 0.35, 0.3), "": (1.0, 0.85, 0.2)}


def side_of(name):
    """'l', 'r' or '' for a joint or bone name."""
    return name[-1] if name.endswith(("_l", "_r")) else ""


def clip_size(clip):
    w, h = clip.size
    return int(w), int(h)


def video_path(clip):
    """The path the core opens for ``clip``: the movie file, or the folder of an image sequence."""
    path = bpy.path.abspath(clip.filepath, library=clip.library)
    return os.path.dirname(path) if clip.source == 'SEQUENCE' else path


def pixels_from_co(co, size):
    """(..., 2) normalised marker coordinates -> (..., 2) pixels (core convention)."""
    co = np.asarray(co, dtype=np.float64)
    w, h = size
    return np.stack([co[..., 0] * w - 0.5, (1.0 - co[..., 1]) * h - 0.5], axis=-1)


def co_from_pixels(xy, size):
    """(..., 2) pixels (core convention) -> (..., 2) normalised marker coordinates."""
    xy = np.asarray(xy, dtype=np.float64)
    w, h = size
    return np.stack([(xy[..., 0] + 0.5) / w, 1.0 - (xy[..., 1] + 0.5) / h], axis=-1)


def joint_tracks(clip, *, required=True):
    """{joint: MovieTrackingTrack} of the clip's joint tracks; raises if one is missing."""
    joints = skeleton_model().JOINTS
    tracks = clip.tracking.tracks
    found = {name: tracks.get(name) for name in joints}
    missing = [name for name, track in found.items() if track is None]
    if missing and required:
        raise vidmocap_error()(f"clip {clip.name!r}: no track for joint {missing[0]!r} "
                               f"(use Add Joint Markers)")
    return {name: track for name, track in found.items() if track is not None}


def default_layout(size):
    """A stick figure for frame one: (16, 2) pixels, standing in the middle of a W x H image.

    The rest pose of core.body seen from the front (the person's left on the image's right),
    arms opened 25 degrees from the body and legs 6 degrees so that no two markers overlap,
    70 % of the image height tall.
    """
    sk = skeleton_model()
    w, h = size
    rest = {name: np.array([x, z]) for name, (x, _y, z) in sk.REST_POSE_UNIT.items()}
    # negative angles turn the person's left limbs outwards (towards +x)
    for chain, angle in ((("shoulder_l", "elbow_l", "wrist_l"), -25.0),
                         (("shoulder_r", "elbow_r", "wrist_r"), 25.0),
                         (("hip_l", "knee_l", "ankle_l"), -6.0),
                         (("hip_r", "knee_r", "ankle_r"), 6.0)):
        a = math.radians(angle)
        # rotate each point of the chain about its first joint, in the (x, z) plane
        rot = np.array([[math.cos(a), math.sin(a)], [-math.sin(a), math.cos(a)]])
        origin = rest[chain[0]]
        for name in chain[1:]:
            rest[name] = origin + rot @ (rest[name] - origin)
    scale = 0.7 * h
    xy = np.array([[w / 2.0 + rest[name][0] * scale, h * 0.85 - rest[name][1] * scale]
                   for name in sk.JOINTS])
    return xy


def ensure_joint_tracks(clip):
    """Create the missing joint tracks (named, coloured by side); returns {joint: track}."""
    sk = skeleton_model()
    tracks = clip.tracking.tracks
    for name in sk.JOINTS:
        if tracks.get(name) is None:
            track = tracks.new(name=name)
            track.use_custom_color = True
            track.color = SIDE_COLORS[side_of(name)]
    return joint_tracks(clip)


def place_markers(clip, clip_frame, xy):
    """Keyed markers for all 16 joints at ``clip_frame`` from (16, 2) pixels; selects the tracks.

    Their pattern squares are small (4 % of the image height across), so they mark the joint
    without hiding the person.
    """
    size = clip_size(clip)
    co = co_from_pixels(xy, size)
    tracks = ensure_joint_tracks(clip)
    # pattern corners are relative to the marker, in normalised units
    half_x, half_y = PATTERN_HALF_HEIGHT * size[1] / size[0], PATTERN_HALF_HEIGHT
    corners = ((-half_x, -half_y), (half_x, -half_y), (half_x, half_y), (-half_x, half_y))
    for i, name in enumerate(skeleton_model().JOINTS):
        marker = tracks[name].markers.insert_frame(clip_frame, co=tuple(co[i]))
        marker.is_keyed = True
        marker.mute = False
        marker.pattern_corners = corners
        tracks[name].select = True


def _marker_arrays(track):
    """(frames (M,) int, co (M, 2) float, keyed (M,) bool, mute (M,) bool) of a track's markers."""
    markers = track.markers
    n = len(markers)
    frames = np.empty(n, dtype=np.int32)
    co = np.empty(2 * n, dtype=np.float32)
    keyed = np.empty(n, dtype=bool)
    mute = np.empty(n, dtype=bool)
    markers.foreach_get("frame", frames)
    markers.foreach_get("co", co)
    markers.foreach_get("is_keyed", keyed)
    markers.foreach_get("mute", mute)
    return frames, co.reshape(n, 2).astype(np.float64), keyed, mute


def keyed_points(clip):
    """{clip frame: {joint: (x, y) pixels}} of every keyed joint marker.

    A keyed marker is the artist's position even when disabled: dragging a disabled (lost) marker
    in the Clip Editor keys it but leaves it disabled, and that is how a lost joint gets fixed.
    """
    size = clip_size(clip)
    out = {}
    for name, track in joint_tracks(clip).items():
        frames, co, keyed, _mute = _marker_arrays(track)
        xy = pixels_from_co(co, size)
        for frame, point in zip(frames[keyed], xy[keyed]):
            out.setdefault(int(frame), {})[name] = (float(point[0]), float(point[1]))
    return out


def enable_keyed(clip):
    """Enable every keyed joint marker (once honoured as a keyframe it is no longer lost)."""
    for track in joint_tracks(clip).values():
        for marker in track.markers:
            if marker.is_keyed and marker.mute:
                marker.mute = False


def start_frame(clip):
    """The first clip frame on which all 16 joints are keyed; raises if there is none."""
    joints = skeleton_model().JOINTS
    complete = [f for f, points in keyed_points(clip).items() if len(points) == len(joints)]
    if not complete:
        raise vidmocap_error()(f"clip {clip.name!r}: no frame has all 16 joint markers placed")
    return min(complete)


def load_state(clip):
    """The last tracking run's state (see properties.track_state): a dict, empty if none."""
    text = clip.vidmocap.track_state
    return json.loads(text) if text else {}


def save_state(clip, state):
    clip.vidmocap.track_state = json.dumps(state, separators=(",", ":"))
    clip.vidmocap.track_revision += 1


_confidence_cache = {}


def confidence_lookup(clip):
    """{clip frame: (16,) confidence} of the last run, cached by the clip's track revision."""
    key = (clip.name_full, clip.vidmocap.track_revision)
    if key not in _confidence_cache:
        _confidence_cache.clear()
        state = load_state(clip)
        _confidence_cache[key] = {int(f): np.asarray(c, dtype=np.float64) for f, c in
                                  zip(state.get("frames", ()), state.get("confidence", ()))}
    return _confidence_cache[key]


def read_tracks(clip, *, fps=None):
    """The joints on the clip as core Tracks, over the frames from the start frame on where every
    joint has a marker (the run stops at the first frame missing one).

    Confidence per joint-frame: 1 for keyed markers, the tracker's for tracked ones, 0 for
    disabled markers with no recorded confidence, 1 for other markers (e.g. Blender's own tracker).
    """
    formats = core_module("io.formats")
    sk = skeleton_model()
    size = clip_size(clip)
    first = start_frame(clip)
    per_joint = {}
    for name, track in joint_tracks(clip).items():
        frames, co, keyed, mute = _marker_arrays(track)
        per_joint[name] = {int(f): (c, k, m) for f, c, k, m in zip(frames, co, keyed, mute)}
    frames = []
    frame = first
    while all(frame in per_joint[name] for name in sk.JOINTS):
        frames.append(frame)
        frame += 1
    confidence_of = confidence_lookup(clip)
    n = len(frames)
    co = np.empty((n, len(sk.JOINTS), 2))
    conf = np.empty((n, len(sk.JOINTS)))
    for i, frame in enumerate(frames):
        recorded = confidence_of.get(frame)
        for j, name in enumerate(sk.JOINTS):
            c, keyed, mute = per_joint[name][frame]
            co[i, j] = c
            if keyed:
                conf[i, j] = 1.0
            elif recorded is not None:
                conf[i, j] = recorded[j]
            else:
                conf[i, j] = 0.0 if mute else 1.0
    video_frames = np.asarray(frames, dtype=np.int64) + clip.frame_offset
    presence, model_xyz = model_lookup(clip, frames)
    # the clip's markers are tracked points (by Track Joints, by hand or by Blender's tracker):
    # the solve weighs them at the trackers' expected error, as it weighs a tracks.json of ours
    return formats.Tracks(image_size=size, fps=float(fps or clip.fps or 30.0), frames=video_frames,
                          xy=pixels_from_co(co, size), confidence=conf,
                          model_presence=presence, model_xyz=model_xyz,
                          point_error=core_module("tracks.options").POINT_ERROR)


def model_lookup(clip, frames):
    """The last run's landmark-model 3D on clip ``frames``: ((n,) presence, (n, 16, 3) m), NaN
    where absent, or (None, None) when the run recorded none (the paper's tracker alone)."""
    state = load_state(clip)
    if not state.get("model"):
        return None, None
    n_joints = len(skeleton_model().JOINTS)
    by_frame = {int(f): m for f, m in zip(state.get("frames", ()), state["model"]) if m}
    presence = np.full(len(frames), np.nan)
    xyz = np.full((len(frames), n_joints, 3), np.nan)
    for i, frame in enumerate(frames):
        entry = by_frame.get(int(frame))
        if entry is None:
            continue
        if entry.get("presence") is not None:
            presence[i] = entry["presence"]
        for j, point in enumerate(entry.get("xyz") or ()):
            if point is not None:
                xyz[i, j] = point
    return presence, xyz


def finite_confidence(confidence):
    """Confidences in [0, 1]; a non-finite one (a tracker that could not score) counts as lost."""
    return np.clip(np.nan_to_num(np.asarray(confidence, dtype=np.float64), nan=0.0), 0.0, 1.0)


def write_tracks(clip, tracks, *, keep_keyed=True):
    """Write core Tracks as tracked markers; keyed markers of the artist are left as they are.

    Markers below ``clip.vidmocap.lost_below`` confidence are written disabled. Returns the number
    of joint-frames written disabled.
    """
    sk = skeleton_model()
    size = clip_size(clip)
    co = co_from_pixels(tracks.xy, size)
    clip_frames = np.asarray(tracks.frames, dtype=np.int64) - clip.frame_offset
    lost_below = clip.vidmocap.lost_below
    confidence = finite_confidence(tracks.confidence)
    disabled = 0
    keyed = keyed_points(clip) if keep_keyed else {}
    for j, name in enumerate(sk.JOINTS):
        markers = joint_tracks(clip)[name].markers
        for i, frame in enumerate(clip_frames):
            frame = int(frame)
            if name in keyed.get(frame, ()):
                continue
            if not np.all(np.isfinite(co[i, j])):
                continue
            marker = markers.insert_frame(frame, co=tuple(co[i, j]))
            marker.is_keyed = False
            marker.mute = bool(confidence[i, j] < lost_below)
            disabled += marker.mute
    return disabled


def merge_state(clip, tracks, keyframes_used):
    """Record a run's confidences (merged over frames tracked before) and the keyframes it used."""
    state = load_state(clip)
    by_frame = {int(f): c for f, c in zip(state.get("frames", ()), state.get("confidence", ()))}
    model = {int(f): m for f, m in zip(state.get("frames", ()), state.get("model", ()))}
    presence, model_xyz = tracks.model_presence, tracks.model_xyz
    for k, (frame, conf) in enumerate(zip(np.asarray(tracks.frames) - clip.frame_offset,
                                          finite_confidence(tracks.confidence))):
        by_frame[int(frame)] = np.round(conf, 4).tolist()
        model.pop(int(frame), None)
        if model_xyz is not None:
            # the landmark model's 3D, as tracks.json holds it (4 decimals, null where absent)
            p = presence[k] if presence is not None else np.nan
            model[int(frame)] = {
                "presence": float(np.round(p, 4)) if np.isfinite(p) else None,
                "xyz": [np.round(v, 4).tolist() if np.isfinite(v).all() else None
                        for v in model_xyz[k]]}
    frames = sorted(by_frame)
    state = {"frames": frames, "confidence": [by_frame[f] for f in frames],
             "keyframes": {str(f): pts for f, pts in keyframes_used.items()}}
    if model:
        state["model"] = [model.get(f) for f in frames]
    save_state(clip, state)
