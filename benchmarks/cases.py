"""Benchmark case folders (../shared/bench/clips/NAME): clip, frame-one markers, ground truth.

A case folder holds clip.mp4 or frames/ (an image sequence), markers.json and gt.json, in the
formats of ../shared/bench/README.md.
"""

import json
import os
from dataclasses import dataclass

import numpy as np

from core.errors import VidmocapError
from core.io.formats import Tracks, read_markers
from core.body import JOINT_INDEX, JOINTS


@dataclass
class Case:
    """One benchmark case.

    name: folder name; folder: its path; clip_path: clip.mp4 or the frames/ folder;
    markers: core.io.formats.Markers of frame one; image_size: (W, H); fps: float;
    frames: (F,) int64, 1-based; true_xy: (F, 16, 2) float64 pixels; visible: (F, 16) bool;
    scored: joint indices the 2D metrics count; true_xyz: (F, 16, 3) float64 metres, camera
    space, or None when the case has no 3D truth; camera: gt.json's camera dict or None.
    """
    name: str
    folder: str
    clip_path: str
    markers: object
    image_size: tuple
    fps: float
    frames: np.ndarray
    true_xy: np.ndarray
    visible: np.ndarray
    scored: list
    true_xyz: object
    camera: object


def find_clip(folder):
    """The clip of a case folder: clip.mp4, else the frames/ image folder."""
    for candidate in ("clip.mp4", "frames"):
        path = os.path.join(folder, candidate)
        if os.path.exists(path):
            return path
    raise VidmocapError(f"{folder}: no clip.mp4 or frames/ folder")


def load_case(folder):
    """Read a case folder into a Case; raises VidmocapError naming what is missing."""
    folder = os.path.abspath(folder)
    gt_path = os.path.join(folder, "gt.json")
    try:
        with open(gt_path, encoding="utf-8") as f:
            gt = json.load(f)
    except (OSError, json.JSONDecodeError) as err:
        raise VidmocapError(f"{gt_path}: cannot read the ground truth ({err})") from None
    missing = [name for name in JOINTS if name not in gt.get("joints", {})]
    if missing:
        raise VidmocapError(f"{gt_path}: joint {missing[0]!r} is missing")
    entries = [gt["joints"][name] for name in JOINTS]
    has_3d = all("xyz_cam" in entry for entry in entries)
    return Case(
        name=os.path.basename(folder), folder=folder, clip_path=find_clip(folder),
        markers=read_markers(os.path.join(folder, "markers.json")),
        image_size=tuple(gt["image_size"]), fps=float(gt.get("fps", 30.0)),
        frames=np.asarray(gt["frames"], dtype=np.int64),
        true_xy=np.stack([np.asarray(e["xy"], dtype=np.float64) for e in entries], axis=1),
        visible=np.stack([np.asarray(e["visible"], dtype=bool) for e in entries], axis=1),
        scored=[JOINT_INDEX[name] for name in (gt.get("scored_joints") or JOINTS)],
        true_xyz=(np.stack([np.asarray(e["xyz_cam"], dtype=np.float64) for e in entries], axis=1)
                  if has_3d else None),
        camera=gt.get("camera"))


def find_cases(clips_folder):
    """Every case folder (one holding gt.json and markers.json) directly under clips_folder, by name."""
    if not os.path.isdir(clips_folder):
        raise VidmocapError(f"{clips_folder}: no such folder of benchmark cases")
    names = sorted(n for n in os.listdir(clips_folder)
                   if os.path.isfile(os.path.join(clips_folder, n, "gt.json"))
                   and os.path.isfile(os.path.join(clips_folder, n, "markers.json")))
    if not names:
        raise VidmocapError(f"{clips_folder}: holds no case folders (gt.json + markers.json)")
    return [os.path.join(clips_folder, n) for n in names]


def tracks_from_ground_truth(case):
    """The true 2D joints as a Tracks, confidence 1 on every joint-frame.

    This is what the 3D benchmark's "from ground-truth 2D" rows reconstruct from: the
    reconstruction measured alone, without tracking error.
    """
    confidence = np.ones(case.visible.shape)
    return Tracks(image_size=case.image_size, fps=case.fps, frames=case.frames.copy(),
                  xy=case.true_xy.copy(), confidence=confidence)


def prediction_xy(tracks, case):
    """A Tracks laid onto the case's frames: (F, 16, 2) pixels, NaN where a frame is missing."""
    out = np.full(case.true_xy.shape, np.nan)
    row = {int(f): i for i, f in enumerate(case.frames)}
    for k, frame in enumerate(tracks.frames):
        if int(frame) in row:
            out[row[int(frame)]] = tracks.xy[k]
    return out
