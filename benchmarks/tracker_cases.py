"""What the tracker-only benchmark scripts (jitter.py, corrections.py) share: their common
arguments and the loop over the selected cases in a process pinned to one CPU.

    add_arguments(parser)    --clips, --only, --options (TrackerOptions as JSON), --cpu
    pin(args)                this process on one CPU, OpenCV, OpenMP and BLAS at one thread
    selected_cases(args)     yields (Case, DecodedClip, TrackerOptions) per selected case
    jittered_markers(markers, seed, sigma)
                             the frame-one markers of one jittered run (seed 0: as given)

Call ``pin`` before anything imports numpy (OpenBLAS reads its thread count when it loads);
this module imports neither numpy nor OpenCV at the top.
"""

import json
import os

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def add_arguments(parser):
    """Add --clips, --only, --options and --cpu to an argparse parser."""
    parser.add_argument("--clips", default=os.path.join(os.path.dirname(REPO), "shared", "bench",
                                                        "clips"))
    parser.add_argument("--only", help="comma-separated case names (default: every case)")
    parser.add_argument("--options", default="{}", help="TrackerOptions fields as JSON")
    parser.add_argument("--cpu", type=int, default=max(os.sched_getaffinity(0)))


def pin(args):
    """Pin this process to ``args.cpu``, with OpenCV, OpenMP and BLAS at one thread."""
    os.sched_setaffinity(0, {args.cpu})
    os.environ["OMP_NUM_THREADS"] = "1"
    import cv2
    cv2.setNumThreads(1)


def selected_cases(args):
    """Yield (case, its frames decoded once, the TrackerOptions of ``args.options``) for every
    case of ``args.clips`` named in ``args.only`` (all when not given)."""
    from benchmarks.cases import find_cases, load_case
    from benchmarks.sources import DecodedClip
    from core.tracks.tracker import TrackerOptions

    options = TrackerOptions(**json.loads(args.options))
    wanted = set(args.only.split(",")) if args.only else None
    for folder in find_cases(args.clips):
        case = load_case(folder)
        if wanted and case.name not in wanted:
            continue
        yield case, DecodedClip(case.clip_path), options


def jittered_markers(markers, seed, sigma):
    """The markers of one run of the jitter protocol: seed 0 as given, seed k > 0 plus
    Gaussian noise of ``sigma`` px from numpy default_rng(k) (what an artist's hand varies by).
    markers: core.io.formats.Markers; returns a new Markers."""
    import numpy as np

    from core.io.formats import Markers

    xy = np.asarray(markers.xy, np.float64)
    if seed:
        xy = xy + np.random.default_rng(seed).normal(0.0, sigma, xy.shape)
    return Markers(image_size=markers.image_size, frame=markers.frame, xy=xy)
