"""Our tracker's 2D scores averaged over small perturbations of the frame-one markers.

    python benchmarks/experiments/jitter.py [--clips ../shared/bench/clips] [--only NAME,...] [--seeds 8]
                                [--sigma 1.0] [--options '{"flow_share": 0}'] [--cpu N]

One tracking result per clip swings with any small change (cmu-walk's pck20 between 0.22 and
0.52), so comparing two builds or two option sets on one run each mostly measures that chaos.
This script tracks every clip ``--seeds`` times: seed 0 from the markers as given, seed k > 0
from the markers plus Gaussian noise of ``--sigma`` pixels (numpy default_rng(k), what an
artist's hand varies by), and prints per clip the mean pck20 and lost and each seed's pck20,
then the means over the clips. The tracker is the paper's (``track_clip(detector="off")``), the
one --options (TrackerOptions fields as JSON) configures. Frames are decoded
once; the process pins itself to one CPU (the last one by default) and OpenCV to one thread.
"""

import argparse
import os
import sys

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, REPO)

from benchmarks import tracker_cases  # noqa: E402


def jittered_scores(case, source, options, seeds, sigma):
    """pck20 and lost of each seed's run on one case: two (seeds,) float64 arrays."""
    import numpy as np

    from core.sample.metrics import score_2d
    from core.tracks.tracker import track_clip

    pck20, lost = [], []
    for seed in range(seeds):
        markers = tracker_cases.jittered_markers(case.markers, seed, sigma)
        # the paper's tracker (detector off): the one TrackerOptions configure
        tracks = track_clip(source, markers, options=options, detector="off")
        scores = score_2d(tracks.xy, case.true_xy, case.visible, case.scored)
        pck20.append(scores["pck20"])
        lost.append(scores["lost"])
    return np.array(pck20), np.array(lost)


def main(argv=None):
    parser = argparse.ArgumentParser(prog="benchmarks/jitter.py",
                                     description=__doc__.split("\n")[0])
    tracker_cases.add_arguments(parser)
    parser.add_argument("--seeds", type=int, default=8)
    parser.add_argument("--sigma", type=float, default=1.0, help="marker noise, pixels")
    args = parser.parse_args(argv)
    tracker_cases.pin(args)
    import numpy as np

    means = []
    for case, source, options in tracker_cases.selected_cases(args):
        pck20, lost = jittered_scores(case, source, options, args.seeds, args.sigma)
        means.append((pck20.mean(), lost.mean()))
        print(f"{case.name:16s} pck20 {pck20.mean():.3f} lost {lost.mean():.3f}   seeds: "
              + " ".join(f"{v:.3f}" for v in pck20), flush=True)
    pck20_mean, lost_mean = np.mean(means, axis=0)
    print(f"{'mean':16s} pck20 {pck20_mean:.3f} lost {lost_mean:.3f}   "
          f"({args.seeds} seeds, sigma {args.sigma} px, options {args.options})")


if __name__ == "__main__":
    main()
