"""Anchor: Blender's own tracker (libmv, ``bpy.ops.clip.track_markers``) through the bpy module.

One track per joint at the frame-one markers, tracked forwards to the clip's end with one of two
settings a user would pick:
- "default": Blender's defaults: pattern 21 px, search 71 px, Location motion, Keyframe match,
  prepass on, normalisation off;
- "tuned": pattern 31 px, search 121 px, LocRotScale motion, Previous-frame match, prepass on,
  normalisation on.
A track Blender gives up on (its marker disabled or missing from a frame on) keeps its last
position with confidence 0 from that frame on.

Blender's marker ``co`` is normalised with (0, 0) at the frame's bottom-left corner:
x = co.x * W - 0.5, y = (1 - co.y) * H - 0.5 in the project's pixels.

Timing: the clip is tracked twice; the first (cold) run decodes the frames into Blender's movie
cache, the second (warm) run is timed as "tracking only". Both results must agree.
"""

import os
import time

import numpy as np

from core.errors import VidmocapError
from core.io.formats import Tracks

SETTINGS = {
    "default": {"pattern": 21, "search": 71, "motion_model": "Loc", "pattern_match": "KEYFRAME",
                "prepass": True, "normalization": False},
    "tuned": {"pattern": 31, "search": 121, "motion_model": "LocRotScale",
              "pattern_match": "PREV_FRAME", "prepass": True, "normalization": True},
}


def _blender_clip_file(clip_path):
    """The file Blender loads: the movie itself, or the first image of an image folder."""
    if os.path.isdir(clip_path):
        images = sorted(os.listdir(clip_path))
        if not images:
            raise VidmocapError(f"{clip_path}: folder holds no images")
        return os.path.join(clip_path, images[0])
    return clip_path


def _clip_editor(clip):
    """Turn the first window's last area into a clip editor showing clip; returns override kwargs."""
    import bpy
    window = bpy.context.window_manager.windows[0]
    area = window.screen.areas[-1]
    area.type = "CLIP_EDITOR"
    space = area.spaces.active
    space.clip = clip
    region = next(r for r in area.regions if r.type == "WINDOW")
    return {"window": window, "area": area, "region": region, "space_data": space,
            "edit_movieclip": clip}


def _read_tracks(clip, names, first, last, width, height):
    """Marker positions per frame as ((F, J, 2) pixels, (F, J) confidence), lost held at last."""
    count = last - first + 1
    xy = np.full((count, len(names), 2), np.nan)
    confidence = np.zeros((count, len(names)))
    for j, name in enumerate(names):
        track = clip.tracking.tracks[name]
        alive = True
        for k, frame in enumerate(range(first, last + 1)):
            marker = track.markers.find_frame(frame, exact=True) if alive else None
            if marker is None or marker.mute:
                alive = False
                xy[k, j] = xy[k - 1, j]
                continue
            # pixel = (co.x W - 0.5, (1 - co.y) H - 0.5)
            xy[k, j] = (marker.co[0] * width - 0.5, (1.0 - marker.co[1]) * height - 0.5)
            confidence[k, j] = 1.0
    return xy, confidence


def track_blender(clip_path, markers, setting):
    """Track markers (core.io.formats.Markers) through the clip with SETTINGS[setting].

    Returns (Tracks, timings): timings {"wall_seconds", "cpu_seconds"} of the warm run of
    ``track_markers`` (frames already decoded; CPU time of all of Blender's threads) and
    "cold_seconds", the first run's wall time (decoding included).
    """
    import bpy
    options = SETTINGS[setting]
    for old in list(bpy.data.movieclips):
        bpy.data.movieclips.remove(old)
    clip = bpy.data.movieclips.load(_blender_clip_file(clip_path))
    width, height = clip.size
    if (width, height) != tuple(markers.image_size):
        raise VidmocapError(f"{clip_path}: Blender reads {width}x{height}, markers are for "
                            f"{markers.image_size[0]}x{markers.image_size[1]}")
    first = markers.frame
    last = clip.frame_start + clip.frame_duration - 1
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = first, last
    settings = clip.tracking.settings
    settings.default_pattern_size = options["pattern"]
    settings.default_search_size = options["search"]
    settings.default_motion_model = options["motion_model"]
    settings.default_pattern_match = options["pattern_match"]
    settings.use_default_brute = options["prepass"]
    settings.use_default_normalization = options["normalization"]
    names = [f"joint{j:02d}" for j in range(len(markers.xy))]
    seconds = []
    cpu_seconds = []
    results = []
    with bpy.context.temp_override(**_clip_editor(clip)):
        scene.frame_current = first
        for name, (x, y) in zip(names, markers.xy):
            # co = ((x + 0.5) / W, 1 - (y + 0.5) / H)
            bpy.ops.clip.add_marker(location=((x + 0.5) / width, 1.0 - (y + 0.5) / height))
            clip.tracking.tracks.active.name = name
        for _run in ("cold", "warm"):
            for track in clip.tracking.tracks:
                track.select = True
                for frame in [m.frame for m in track.markers if m.frame != first]:
                    track.markers.delete_frame(frame)
            scene.frame_current = first
            start, start_cpu = time.perf_counter(), time.process_time()
            outcome = bpy.ops.clip.track_markers(backwards=False, sequence=True)
            seconds.append(time.perf_counter() - start)
            cpu_seconds.append(time.process_time() - start_cpu)
            if outcome != {"FINISHED"}:
                raise VidmocapError(f"{clip_path}: Blender's track_markers returned {outcome}")
            results.append(_read_tracks(clip, names, first, last, width, height))
    (xy, confidence), (xy_warm, confidence_warm) = results
    if not (np.allclose(xy, xy_warm, equal_nan=True) and np.array_equal(confidence, confidence_warm)):
        raise VidmocapError(f"{clip_path}: Blender's cold and warm tracking runs differ")
    tracks = Tracks(image_size=(width, height), fps=float(clip.fps or 30.0),
                    frames=np.arange(first, last + 1, dtype=np.int64), xy=xy_warm,
                    confidence=confidence_warm)
    return tracks, {"wall_seconds": seconds[1], "cpu_seconds": cpu_seconds[1],
                    "cold_seconds": seconds[0]}
