"""The 3D reconstruction on synthetic clips with known cameras: a check against tuning on the
bench's four clips.

    python benchmarks/synthetic_3d.py
    python benchmarks/synthetic_3d.py --timing    # seconds to solve a 300-frame walk
                                                  # (also with a landmark-model cue)

Seven clips (core.sample's walk, run and wave motions, seed 11, 90 frames at 30 fps, a
1.7 m body, a 900 px camera looking at the path's middle from 3.5-9 m, 1 px of seeded
Gaussian noise on every joint), solved with the true focal length and height by the full
method; prints mpjpe / pa_mpjpe (mm) per clip and their averages.
"""

import argparse
import dataclasses
import os
import sys
import time

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if REPO not in sys.path:
    sys.path.insert(0, REPO)

import numpy as np  # noqa: E402

from core.skeleton.camera import CameraSpec  # noqa: E402
from core.io.formats import Tracks  # noqa: E402
from core.sample.metrics import score_3d  # noqa: E402
from core.skeleton.solve import solve  # noqa: E402
from core.sample import (look_at_camera, project, run_motion, walk_motion,  # noqa: E402
                            wave_motion, world_to_camera)

SIZE = (960, 540)
FOCAL_PX = 900.0
HEIGHT_M = 1.7
FRAMES = 90
# (name, motion, its keywords, camera distance m)
CLIPS = (("walk, facing", walk_motion, dict(heading_deg=0.0, speed_mps=1.0), 6.0),
         ("walk, sideways", walk_motion, dict(heading_deg=90.0, speed_mps=1.0), 6.0),
         ("walk, 45 degrees", walk_motion, dict(heading_deg=45.0, speed_mps=1.0), 5.0),
         ("run, sideways", run_motion, dict(heading_deg=90.0, speed_mps=3.0), 9.0),
         ("run, 30 degrees", run_motion, dict(heading_deg=30.0, speed_mps=3.0), 9.0),
         ("wave, facing", wave_motion, dict(heading_deg=0.0), 3.5),
         ("wave, 40 degrees", wave_motion, dict(heading_deg=40.0), 3.5))


def synthetic_clip(motion, keywords, distance_m, frames=FRAMES):
    """(Tracks, (F, 16, 3) true camera-space joints m) of one clip of ``frames`` frames."""
    world = motion(frames, fps=30.0, height_m=HEIGHT_M, seed=11, **keywords)
    centre = world[:, 3].mean(axis=0)
    camera = look_at_camera((centre[0], centre[1] - distance_m, 1.4), (centre[0], centre[1], 0.9),
                            focal_px=FOCAL_PX, image_size=SIZE)
    xy = project(world, camera) + np.random.default_rng(5).normal(0.0, 1.0, (frames, 16, 2))
    tracks = Tracks(SIZE, 30.0, np.arange(1, frames + 1), xy, np.ones((frames, 16)))
    return tracks, world_to_camera(world, camera)


def timing(frames=300):
    """Print the wall and CPU seconds of solving a ``frames``-frame sideways walk, with the
    focal length given and estimated, and given with a landmark-model cue (the true 3D,
    hips-centred, as tracks.json's model_3d)."""
    tracks, truth = synthetic_clip(walk_motion, dict(heading_deg=90.0, speed_mps=1.0), 6.0,
                                   frames=frames)
    cued = dataclasses.replace(tracks, model_presence=np.ones(frames),
                               model_xyz=truth - truth[:, [3]])
    for label, camera, clip in (("focal given", CameraSpec(focal_px=FOCAL_PX), tracks),
                                ("focal estimated", None, tracks),
                                ("focal given, model cue", CameraSpec(focal_px=FOCAL_PX), cued)):
        wall, cpu = time.perf_counter(), time.process_time()
        solve(clip, camera=camera, height_m=HEIGHT_M)
        print(f"{frames} frames, {label}: {time.perf_counter() - wall:.1f} s wall, "
              f"{time.process_time() - cpu:.1f} s CPU", flush=True)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--timing", action="store_true",
                        help="time a 300-frame walk instead of scoring the seven clips")
    if parser.parse_args().timing:
        timing()
        return
    scores = []
    for name, motion, keywords, distance in CLIPS:
        tracks, truth = synthetic_clip(motion, keywords, distance)
        skeleton = solve(tracks, camera=CameraSpec(focal_px=FOCAL_PX), height_m=HEIGHT_M)
        result = score_3d(skeleton.xyz, truth)
        scores.append((result["mpjpe_mm"], result["pa_mpjpe_mm"]))
        print(f"{name:18s} mpjpe {scores[-1][0]:6.1f}  pa_mpjpe {scores[-1][1]:5.1f}", flush=True)
    mpjpe, pa = np.mean(scores, axis=0)
    print(f"{'average':18s} mpjpe {mpjpe:6.1f}  pa_mpjpe {pa:5.1f}")


if __name__ == "__main__":
    main()
