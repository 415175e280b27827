"""End-to-end 3D scores (our tracker, then the solve) averaged over small marker perturbations.

    python benchmarks/experiments/e2e_jitter.py --work W [--clips ../shared/bench/clips] [--only NAME,...]
                                    [--seeds 6] [--sigma 1.0] [--options '{"refine": false}']
                                    [--tracker-options '{}'] [--no-sample] [--retrack] [--cpu N]

One tracking result per clip swings with any small change, and the 3D solve of it swings more
(a tracker change that moved pck20 0.722 -> 0.731 moved the bench's mpjpe 141 -> 150), so a
solver change measured on one set of tracks mostly measures that chaos. For every bench clip with
3D truth and the README's built-in sample (core.cli.demo's, rendered once into W/sample), this
script tracks the clip ``--seeds`` times (seed 0 from the markers as given, seed k > 0 from the
markers plus Gaussian noise of ``--sigma`` px, numpy default_rng(k), as benchmarks/jitter.py),
solves each with the true focal length and the actor's stature
(benchmarks.reconstruction.actor_stature_m) and the SolveOptions of ``--options``, and prints
per clip the gt-2d scores, the mean and standard deviation over the seeds of mpjpe and
pa_mpjpe (mm), and each seed's mpjpe (nan: the solve failed, left out of the mean and counted);
then the means over the bench clips (the sample apart).
The tracker is the paper's (``track_clip(detector="off")``), the one --tracker-options configures.
The tracks are cached in W/tracks/NAME.seedK.sigmaS.pkl (xy, confidence, frames, fps, size), so a
solver change re-measures in the solve's time only; --retrack tracks again (do so after a
tracker change). The process pins itself to one CPU (the last one by default).
"""

import argparse
import json
import os
import pickle
import sys

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
if REPO not in sys.path:
    sys.path.insert(0, REPO)

from benchmarks import tracker_cases  # noqa: E402

SAMPLE_NAME = "sample"


def sample_case_folder(work):
    """The built-in sample (core.cli.demo's motion, size, seed and length) rendered into
    work/sample once; returns the folder."""
    from core.cli import demo as cli_demo
    from core.sample import render_case

    folder = os.path.join(work, SAMPLE_NAME)
    if not os.path.isfile(os.path.join(folder, "gt.json")):
        render_case(folder, motion=cli_demo.SAMPLE_MOTION, n_frames=cli_demo.SAMPLE_FRAMES,
                    image_size=cli_demo.SAMPLE_IMAGE_SIZE, seed=cli_demo.SAMPLE_SEED)
    return folder


def cached_tracks(case, seed, sigma, work, *, retrack=False, options=None):
    """Our tracker's Tracks of ``case`` from its markers jittered by seed (0: as given), read
    from the cache in work/tracks or tracked and cached."""
    from benchmarks.sources import DecodedClip
    from core.io.formats import Tracks
    from core.tracks.tracker import track_clip

    path = os.path.join(work, "tracks", f"{case.name}.seed{seed}.sigma{sigma:g}.pkl")
    if os.path.isfile(path) and not retrack:
        with open(path, "rb") as f:
            d = pickle.load(f)
        return Tracks(image_size=d["size"], fps=d["fps"], frames=d["frames"], xy=d["xy"],
                      confidence=d["conf"])
    markers = tracker_cases.jittered_markers(case.markers, seed, sigma)
    # the paper's tracker (detector off): the one TrackerOptions configure
    tracks = track_clip(DecodedClip(case.clip_path), markers, options=options, detector="off")
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path + ".part", "wb") as f:
        pickle.dump(dict(xy=tracks.xy, conf=tracks.confidence, frames=tracks.frames,
                         fps=tracks.fps, size=tracks.image_size), f)
    os.replace(path + ".part", path)
    return tracks


def solve_scores(case, tracks, solve_options):
    """mpjpe_mm and pa_mpjpe_mm (core.sample.metrics.score_3d) of one solve of ``tracks``, true focal
    and the actor's stature; NaN when the solve fails."""
    from benchmarks.reconstruction import DEFAULT_HEIGHT_M, actor_stature_m
    from core.skeleton.camera import CameraSpec
    from core.errors import VidmocapError
    from core.sample.metrics import score_3d
    from core.skeleton.solve import solve

    height = actor_stature_m(case.folder) or DEFAULT_HEIGHT_M
    try:
        skeleton = solve(tracks, camera=CameraSpec(focal_px=float(case.camera["focal_px"])),
                         height_m=height, options=solve_options)
    except VidmocapError:
        return float("nan"), float("nan")
    scores = score_3d(skeleton.xyz[:len(case.true_xyz)], case.true_xyz)
    return scores["mpjpe_mm"], scores["pa_mpjpe_mm"]


def main(argv=None):
    parser = argparse.ArgumentParser(prog="benchmarks/e2e_jitter.py",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("--clips", default=os.path.join(os.path.dirname(REPO), "shared", "bench",
                                                        "clips"))
    parser.add_argument("--only", help="comma-separated case names (default: every case)")
    parser.add_argument("--cpu", type=int, default=max(os.sched_getaffinity(0)))
    parser.add_argument("--work", required=True, help="folder for the cached tracks and sample")
    parser.add_argument("--seeds", type=int, default=6)
    parser.add_argument("--sigma", type=float, default=1.0, help="marker noise, pixels")
    parser.add_argument("--options", default="{}", help="SolveOptions fields as JSON")
    parser.add_argument("--tracker-options", default="{}", help="TrackerOptions fields as JSON")
    parser.add_argument("--no-sample", action="store_true", help="leave out the built-in sample")
    parser.add_argument("--retrack", action="store_true", help="ignore the cached tracks")
    args = parser.parse_args(argv)
    tracker_cases.pin(args)
    import numpy as np

    from benchmarks.cases import find_cases, load_case, tracks_from_ground_truth
    from core.skeleton.reconstruct import SolveOptions
    from core.tracks.tracker import TrackerOptions

    solve_options = SolveOptions(**json.loads(args.options))
    tracker_options = TrackerOptions(**json.loads(args.tracker_options))
    wanted = set(args.only.split(",")) if args.only else None
    folders = find_cases(args.clips)
    if not args.no_sample:
        folders.append(sample_case_folder(args.work))
    bench = []
    for folder in folders:
        case = load_case(folder)
        if case.true_xyz is None or (wanted and case.name not in wanted):
            continue
        gt = solve_scores(case, tracks_from_ground_truth(case), solve_options)
        runs = np.array([solve_scores(case, cached_tracks(case, seed, args.sigma, args.work,
                                                          retrack=args.retrack,
                                                          options=tracker_options),
                                      solve_options)
                         for seed in range(args.seeds)])
        mean, spread = np.nanmean(runs, axis=0), np.nanstd(runs, axis=0)
        if case.name != SAMPLE_NAME:
            bench.append((*gt, *mean, *spread))
        print(f"{case.name:10s} gt-2d {gt[0]:6.1f} / {gt[1]:5.1f}   tracked {mean[0]:6.1f} "
              f"+- {spread[0]:5.1f} / {mean[1]:6.1f} +- {spread[1]:5.1f}   seeds: "
              + " ".join(f"{v:.0f}" for v in runs[:, 0])
              + (f"   ({np.isnan(runs[:, 0]).sum()} failed)" if np.isnan(runs).any() else ""),
              flush=True)
    if bench:
        m = np.mean(bench, axis=0)
        print(f"{'mean':10s} gt-2d {m[0]:6.1f} / {m[1]:5.1f}   tracked {m[2]:6.1f} "
              f"+- {m[4]:5.1f} / {m[3]:6.1f} +- {m[5]:5.1f}   ({len(bench)} bench clips, "
              f"{args.seeds} seeds, sigma {args.sigma} px, options {args.options})")


if __name__ == "__main__":
    main()
