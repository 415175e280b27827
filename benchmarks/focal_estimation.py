"""The focal length estimated from the clip (issue 3): its error on random synthetic walks, and
on the bench clips with the solve's scores.

    python benchmarks/focal_estimation.py synthetic [--clips 80] [--bone-lengths]
    python benchmarks/focal_estimation.py bench --tracks-dir D [--clips walk,run-side,...]

synthetic: seeded random walks (core.sample's walker, 1.75 m, 0.8-1.5 m/s, heading 0-270
degrees, straight or turning 20 deg/s, 90 or 150 frames, 1 px of noise) seen by random cameras
(600-1400 px, 3.5-8 m back, 0.8-2.8 m up, looking at 0.6-1.2 m); prints the upright-figure cue
(core.skeleton.upright_focal) per clip, accepted or why refused, and the accepted clips' median and
largest |error|; with --bone-lengths also the bone-length estimate on those clips
(core.skeleton.focal_estimate, or its 50 mm fallback). bench: each clip of ../shared/bench/clips with
3D truth, from D/CLIP/gt.tracks.json ("gt-2d") and D/CLIP/vidmocap.tracks.json ("tracked"),
solved with the focal estimated at the actor's stature: the focal, its source, why the
upright cue was refused, mpjpe / pa_mpjpe / abs_mpjpe (mm) and their averages.
"""

import argparse
import os
import sys

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if REPO not in sys.path:
    sys.path.insert(0, REPO)

import numpy as np  # noqa: E402

from benchmarks.reconstruction import _truth, actor_stature_m  # noqa: E402
from core.skeleton.focal_estimate import (FALLBACK_FOCAL_MM, FALLBACK_SENSOR_MM, GRID_SIZE,  # noqa: E402
                                 MAX_FRAMES, _costs, curve_minimum)
from core.io.formats import read_tracks  # noqa: E402
from core.sample.metrics import score_3d  # noqa: E402
from core.skeleton.reconstruct import SolveOptions  # noqa: E402
from core.skeleton.solve import solve  # noqa: E402
from core.sample import look_at_camera, project, walk_motion  # noqa: E402
from core.skeleton.upright_focal import upright_focal  # noqa: E402

SIZE = (960, 540)
HEIGHT_M = 1.75
CLIPS_DIR = os.path.join(os.path.dirname(REPO), "shared", "bench", "clips")
BENCH_CLIPS = ("cmu-walk", "run-side", "walk", "wave")


def random_walk(rng, index):
    """(xy (F, 16, 2) px, true focal px, a one-line description) of one random clip."""
    heading = float(rng.choice([0, 45, 90, 135, 180, 270]))
    turn = float(rng.choice([0, 0, 20]))
    frames = int(rng.choice([90, 150]))
    focal = float(rng.uniform(600, 1400))
    distance, eye_height, target = rng.uniform(3.5, 8), rng.uniform(0.8, 2.8), rng.uniform(0.6, 1.2)
    world = walk_motion(frames, fps=30.0, height_m=HEIGHT_M, speed_mps=float(rng.uniform(0.8, 1.5)),
                        heading_deg=heading, turn_deg_per_s=turn, seed=index)
    centre = world[:, 3].mean(axis=0)
    camera = look_at_camera((centre[0], centre[1] - distance, eye_height),
                            (centre[0], centre[1], target), focal_px=focal, image_size=SIZE)
    xy = project(world, camera) + rng.normal(0.0, 1.0, (frames, 16, 2))
    tilt = np.degrees(np.arctan2(eye_height - target, distance))
    return xy, focal, (f"heading {heading:3.0f} turn {turn:2.0f} frames {frames} "
                       f"distance {distance:.1f} m up {eye_height:.1f} m tilt {tilt:4.1f} deg")


def bone_length_focal(xy, principal_point):
    """core.skeleton.focal_estimate's bone-length estimate (px), or its 50 mm fallback."""
    step = max(1, int(np.ceil(len(xy) / MAX_FRAMES)))
    options = SolveOptions()
    candidates = max(SIZE) * np.geomspace(*options.focal_range_px, GRID_SIZE)
    costs = _costs(candidates, xy[::step], np.ones(xy[::step].shape[:2]), principal_point,
                   HEIGHT_M, options, 30.0 / step)
    focal, reliable, _error = curve_minimum(candidates, costs)
    return focal if reliable else FALLBACK_FOCAL_MM / FALLBACK_SENSOR_MM * max(SIZE)


def synthetic(n_clips, with_bone_lengths):
    rng = np.random.default_rng(1)
    centre = np.array([(SIZE[0] - 1) / 2.0, (SIZE[1] - 1) / 2.0])
    errors, bone_errors = [], []
    for index in range(n_clips):
        xy, focal, description = random_walk(rng, index)
        estimate, info = upright_focal(xy, np.ones(xy.shape[:2]), np.arange(len(xy)) / 30.0,
                                       centre, SIZE, height_m=HEIGHT_M,
                                       focal_range=SolveOptions().focal_range_px)
        line = f"{index:3d} {description} focal {focal:6.0f}: "
        if estimate is None:
            print(line + f"refused ({info['refused']})", flush=True)
            continue
        errors.append(estimate / focal - 1.0)
        line += f"upright {estimate / focal:.3f} x (spread {info['log_spread']:.3f})"
        if with_bone_lengths:
            bone = bone_length_focal(xy, centre)
            bone_errors.append(bone / focal - 1.0)
            line += f", bone lengths {bone / focal:.3f} x"
        print(line, flush=True)
    errors = np.abs(errors)
    print(f"accepted {len(errors)} of {n_clips}; |error| median {np.median(errors):.3f}, "
          f"largest {errors.max():.3f}" if len(errors) else f"accepted 0 of {n_clips}")
    if bone_errors:
        print(f"bone lengths on the accepted clips: |error| median "
              f"{np.median(np.abs(bone_errors)):.3f}, largest {np.max(np.abs(bone_errors)):.3f}")


def bench(tracks_dir, clips):
    rows = []
    for clip in clips:
        case_dir = os.path.join(CLIPS_DIR, clip)
        truth, true_focal = _truth(case_dir)
        if truth is None:
            continue
        height = actor_stature_m(case_dir) or HEIGHT_M
        for source, name in (("gt-2d", "gt"), ("tracked", "vidmocap")):
            path = os.path.join(tracks_dir, clip, f"{name}.tracks.json")
            if not os.path.exists(path):
                continue
            skeleton = solve(read_tracks(path), camera=None, height_m=height)
            scores = score_3d(skeleton.xyz[:len(truth)], truth)
            focal = skeleton.extra["focal"]
            rows.append((source, scores["mpjpe_mm"], scores["pa_mpjpe_mm"],
                         scores["abs_mpjpe_mm"]))
            print(f"{clip:9s} {source:8s} focal {skeleton.focal_px:7.1f} px (true "
                  f"{true_focal:.0f}), {focal['source']}; mpjpe {rows[-1][1]:6.1f} pa "
                  f"{rows[-1][2]:6.1f} abs {rows[-1][3]:7.1f}; upright: "
                  f"{focal['upright']['refused'] or 'accepted'}", flush=True)
    for source in ("gt-2d", "tracked"):
        mine = np.array([row[1:] for row in rows if row[0] == source])
        if len(mine):
            print(f"{source:8s} average mpjpe {mine[:, 0].mean():.1f} pa {mine[:, 1].mean():.1f} "
                  f"abs {mine[:, 2].mean():.1f}")


def main(argv=None):
    parser = argparse.ArgumentParser(prog="benchmarks/focal_estimation.py",
                                     description=__doc__.split("\n\n")[0])
    commands = parser.add_subparsers(dest="command", required=True)
    synthetic_parser = commands.add_parser("synthetic", help="random synthetic walks")
    synthetic_parser.add_argument("--clips", type=int, default=80)
    synthetic_parser.add_argument("--bone-lengths", action="store_true",
                                  help="also the bone-length estimate on the accepted clips")
    bench_parser = commands.add_parser("bench", help="the bench clips with 3D truth")
    bench_parser.add_argument("--tracks-dir", required=True,
                              help="folder of CLIP/gt.tracks.json and CLIP/vidmocap.tracks.json")
    bench_parser.add_argument("--clips", default=",".join(BENCH_CLIPS))
    args = parser.parse_args(argv)
    if args.command == "synthetic":
        synthetic(args.clips, args.bone_lengths)
    else:
        bench(args.tracks_dir, args.clips.split(","))


if __name__ == "__main__":
    main()
