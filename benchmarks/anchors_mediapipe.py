"""Anchor: MediaPipe Pose itself (what BlendArMocap runs), in a venv of the benchmark's own.

mediapipe 0.10.21 pins numpy < 2 and brings opencv-contrib-python, which clash with the project's
packages, so it never enters the project's environment: ``ensure_venv`` makes a venv once
(``python -m venv`` + ``pip install mediapipe==0.10.21``) and benchmarks/mediapipe_pose.py runs
inside it, one process per clip, pinned to the worker's CPU.

MediaPipe knows nothing of the markers: it finds a person itself on frame 1 and follows it. Its
33 landmarks become our joints as ``core.tracks.landmarks.joints_from_landmarks`` maps them: the 12 limb
joints at their landmark, neck and pelvis at its stand-ins (the shoulders' centre raised by a fifth
of the trunk, the hips' centre). It has no head_top and no chest, so it is scored on the other 14
(``SHARED_JOINTS``). A frame where it finds no person has no joints (null in tracks.json), which
the scorers count as infinitely far: lost.
"""

import json
import os
import subprocess
import sys
import tempfile

import numpy as np

from core.errors import VidmocapError
from core.io.formats import Tracks
from core.tracks.landmarks import joints_from_landmarks
from core.body import JOINTS

REQUIREMENT = "mediapipe==0.10.21"
VERSION = "0.10.21"
SCRIPT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "mediapipe_pose.py")
# the joints MediaPipe maps (all but head_top and chest), in JOINTS order
SHARED_JOINTS = tuple(name for name in JOINTS if name not in ("head_top", "chest"))


def venv_python(venv):
    return os.path.join(venv, "bin", "python")


def ensure_venv(venv, *, log=None):
    """The venv's python, with mediapipe 0.10.21 in it: made once (about 2 minutes), then reused."""
    python = venv_python(venv)
    check = [python, "-c", f"import mediapipe; assert mediapipe.__version__ == {VERSION!r}"]
    if os.path.exists(python) and subprocess.run(check, capture_output=True).returncode == 0:
        return python
    if log:
        log(f"making {venv} with {REQUIREMENT} (once)")
    for command in ([sys.executable, "-m", "venv", venv],
                    [python, "-m", "pip", "install", "--quiet", "--disable-pip-version-check",
                     REQUIREMENT]):
        done = subprocess.run(command, capture_output=True, text=True)
        if done.returncode != 0:
            tail = (done.stderr.strip().splitlines() or ["no output"])[-1]
            raise VidmocapError(f"{venv}: {' '.join(command[:3])} failed: {tail}")
    if subprocess.run(check, capture_output=True).returncode != 0:
        raise VidmocapError(f"{venv}: mediapipe {VERSION} does not import after pip install")
    return python


def run_pose(python, clip_path, out_path, cpu, *, stream=False):
    """Run benchmarks/mediapipe_pose.py in the venv; returns its JSON document."""
    command = [python, SCRIPT, clip_path, out_path, "--cpu", str(cpu)] + (["--stream"] if stream else [])
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    done = subprocess.run(command, capture_output=True, text=True, env=env)
    if done.returncode != 0:
        tail = "\n".join(done.stderr.strip().splitlines()[-3:])
        raise VidmocapError(f"mediapipe on {clip_path} failed (exit {done.returncode}): {tail}")
    with open(out_path, encoding="utf-8") as f:
        return json.load(f)


def tracks_from_landmarks(document, fps):
    """mediapipe_pose.py's document -> Tracks of the 16 joints (NaN on frames without a person;
    head_top and chest are the stand-ins, never scored); confidence = the landmark's visibility
    (stand-ins: the mean visibility of the limb landmarks)."""
    frames = np.asarray(document["frames"], np.int64)
    xy = np.full((len(frames), len(JOINTS), 2), np.nan)
    confidence = np.zeros((len(frames), len(JOINTS)))
    for k, points in enumerate(document["landmarks"]):
        if points is None:
            continue
        p = np.zeros((39, 3))
        p[:33] = np.asarray(points, np.float64)
        xy[k] = joints_from_landmarks(p[:, :2])
        # per joint: the same map applied to the visibility (a mean for the stand-ins)
        vis = joints_from_landmarks(np.repeat(p[:, 2:3], 2, axis=1))[:, 0]
        confidence[k] = np.clip(vis, 0.0, 1.0)
    return Tracks(image_size=tuple(document["image_size"]), fps=fps, frames=frames, xy=xy,
                  confidence=confidence)


def track_mediapipe(clip_path, fps, cpu, venv):
    """(Tracks, timings) of MediaPipe Pose on a clip decoded into memory first; timings
    {"wall_seconds", "cpu_seconds", "decode_seconds"} of the pose solution alone. ``venv``: one
    ``ensure_venv`` made (run.py makes it before the first case)."""
    python = venv_python(venv)
    if not os.path.exists(python):
        raise VidmocapError(f"{venv}: no venv with mediapipe here (benchmarks/run.py makes it)")
    with tempfile.TemporaryDirectory(prefix="vidmocap-mediapipe-") as tmp:
        document = run_pose(python, clip_path, os.path.join(tmp, "landmarks.json"), cpu)
    timings = {"wall_seconds": document["tracking_seconds"], "cpu_seconds": document["cpu_seconds"],
               "decode_seconds": document["decode_seconds"],
               "frames_without_person": sum(1 for p in document["landmarks"] if p is None)}
    return tracks_from_landmarks(document, fps), timings


def tracks_document(tracks):
    """tracks.json's dict with null (not NaN) where a joint has no position."""
    from core.io.formats import tracks_to_dict
    data = tracks_to_dict(tracks)
    for entry in data["joints"].values():
        entry["xy"] = [None if any(v != v for v in p) else p for p in entry["xy"]]
    return data
