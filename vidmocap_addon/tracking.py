"""Track Joints on a clip: what to (re)track, stepping the core tracker, writing the result back.

Shared by the modal operator (which steps it between redraws) and the headless command (which runs
it through). Re-running tracks only what changed: it restarts at the earliest frame whose keyed
markers differ from those of the last run, or where the last run stopped (Esc), whichever is
first; frames before that keep their tracks.
"""

import numpy as np

from . import clip_data
from .core_access import core_module, skeleton_model, vidmocap_error

_SAME_PX = 0.01  # keyed positions closer than this (pixels) to the last run's count as unchanged


def _changed_frames(keyed, previous):
    """Clip frames whose keyed points differ between ``keyed`` and ``previous`` (JSON form)."""
    previous = {int(f): pts for f, pts in previous.items()}
    changed = []
    for frame in set(keyed) | set(previous):
        a, b = keyed.get(frame, {}), previous.get(frame, {})
        if set(a) != set(b) or any(np.hypot(a[j][0] - b[j][0], a[j][1] - b[j][1]) > _SAME_PX
                                   for j in a):
            changed.append(frame)
    return changed


def _detector(settings):
    """The tracker's detector setting (core.tracks.options.DETECTORS) from the clip's settings."""
    if not settings.use_detector:
        return "off"
    return "fast" if settings.fast_tracking else "on"


def _positions_at(clip, frame):
    """(16, 2) pixels of every joint's marker exactly at clip ``frame``, or None if one is missing."""
    size = clip_data.clip_size(clip)
    tracks = clip_data.joint_tracks(clip)
    co = []
    for name in skeleton_model().JOINTS:
        marker = tracks[name].markers.find_frame(frame, exact=True)
        if marker is None:
            return None
        co.append(tuple(marker.co))
    return clip_data.pixels_from_co(np.array(co), size)


class ClipTracking:
    """One Track Joints run on ``clip``; ``steps()`` yields (done, total), ``finish()`` writes.

    ``up_to_date`` is True (and nothing runs) when every frame is tracked and no keyed marker moved.
    """

    def __init__(self, clip, *, options=None):
        tracker = core_module("tracks.tracker")
        video = core_module("io.video")
        formats = core_module("io.formats")
        self.clip = clip
        size = clip_data.clip_size(clip)
        if clip.frame_duration < 1 or size[0] <= 0 or size[1] <= 0:
            raise vidmocap_error()(f"clip {clip.name!r}: Blender cannot read its frames")
        source = video.open_video(clip_data.video_path(clip))
        if tuple(source.size) != size:
            raise vidmocap_error()(f"clip {clip.name!r}: the file is {source.size[0]}x"
                                   f"{source.size[1]}, the clip {size[0]}x{size[1]}")
        offset = clip.frame_offset
        last_clip_frame = min(clip.frame_duration, source.frame_count - offset)
        self.keyed = clip_data.keyed_points(clip)
        first_full = clip_data.start_frame(clip)
        if first_full >= last_clip_frame:
            raise vidmocap_error()(f"clip {clip.name!r}: the joint markers are on frame "
                                   f"{first_full}, the clip's last frame; nothing to track")
        state = clip_data.load_state(clip)
        tracked = set(state.get("frames", ()))
        untracked = next((f for f in range(first_full, last_clip_frame + 1) if f not in tracked),
                         None)
        changed = [f for f in _changed_frames(self.keyed, state.get("keyframes", {}))
                   if f >= first_full]
        candidates = changed + ([untracked] if untracked is not None else [])
        self.up_to_date = not candidates
        if self.up_to_date:
            return
        start = max(min(candidates), first_full)
        xy = _positions_at(clip, start)
        if xy is None and start > first_full:  # resume from the last frame tracked
            start -= 1
            xy = _positions_at(clip, start)
        if xy is None:  # the last run left no full frame there: start over
            start = first_full
            xy = _positions_at(clip, start)
        self.first_clip_frame = start
        self.last_clip_frame = last_clip_frame
        markers = formats.Markers(image_size=size, frame=start + offset, xy=xy)
        keyframes = {f + offset: pts for f, pts in self.keyed.items() if f > start}
        self.run = tracker.make_run(source, markers, first=start + offset,
                                    last=last_clip_frame + offset, keyframes=keyframes or None,
                                    detector=_detector(clip.vidmocap),
                                    options=options, warn=lambda _message: None)
        self.notice = self.run.notice  # why the landmark model could not run, or None

    def steps(self):
        """Yield (done, total) once per frame tracked."""
        yield from self.run.steps()

    def finish(self):
        """Write what was tracked so far as markers; returns (frames written, disabled joint-frames)."""
        tracks = self.run.result()
        if len(tracks.frames) == 0:
            return 0, 0
        disabled = clip_data.write_tracks(self.clip, tracks)
        clip_data.enable_keyed(self.clip)
        clip_data.merge_state(self.clip, tracks, self.keyed)
        return len(tracks.frames), disabled


def apply_tracks(clip, tracks):
    """Write core Tracks of this clip (a tracks.json of the core tracker, e.g. a batch's) as its
    tracked markers and run state, as a finished Track Joints run would; returns the number of
    joint-frames written disabled."""
    keyed = clip_data.keyed_points(clip)
    disabled = clip_data.write_tracks(clip, tracks)
    clip_data.enable_keyed(clip)
    clip_data.merge_state(clip, tracks, keyed)
    return disabled


def track_through(clip, *, progress=None, options=None):
    """Run Track Joints to the end without a UI; returns (frames written, disabled joint-frames)."""
    run = ClipTracking(clip, options=options)
    if run.up_to_date:
        return 0, 0
    for done, total in run.steps():
        if progress is not None:
            progress(done, total)
    return run.finish()
