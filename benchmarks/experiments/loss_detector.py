"""How well the tracker knows when it has lost a joint: its scores as a classifier against gt.json.

    python benchmarks/experiments/loss_detector.py [--clips ../shared/bench/clips] [--only NAME,...]
                                       [--options '{...}'] [--threshold 0.6] [--cpu N]

Each clip is tracked once from its markers (default options unless --options). On frames 2..N
and the joints gt.json scores, a joint-frame is *lost* when the tracked joint (before the
section 3.2 interpolation, which itself acts on the scores) is more than 0.5 torso lengths from
the truth and *good* when within 0.2 (core.sample.metrics' lost / pck20). For two per joint-frame
scores, ``Tracks.confidence`` (the match ratio S / S_typical the tracker adapts on) and
``TrackingRun.held`` (``core.tracks.loss``), it prints per clip the share of lost joint-frames
scored below --threshold ("lost low") and of good ones scored at or above it ("good high"),
then over all clips those shares and the AUC (the chance that a random lost joint-frame scores
lower than a random good one).
"""

import argparse
import os
import sys

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, REPO)

from benchmarks import tracker_cases  # noqa: E402


def auc_lower(lost, good):
    """P(a lost sample scores lower than a good one), ties counted half: float."""
    import numpy as np
    from scipy.stats import rankdata

    ranks = rankdata(np.concatenate([-lost, -good]))
    n_lost, n_good = len(lost), len(good)
    return float((ranks[:n_lost].sum() - n_lost * (n_lost + 1) / 2) / (n_lost * n_good))


def scored_samples(case, source, options):
    """{score name: (values on lost joint-frames, values on good ones)} for one case."""
    import numpy as np

    from core.sample.metrics import LOST_THRESHOLD, PCK20_THRESHOLD, normalised_errors
    from core.tracks.tracker import TrackingRun

    run = TrackingRun(source, case.markers, options=options)
    for _ in run.steps():
        pass
    err = normalised_errors(np.array(run.xy), case.true_xy, case.scored)       # (J, F - 1)
    lost, good = err > LOST_THRESHOLD, err <= PCK20_THRESHOLD
    out = {}
    for name, values in (("confidence", run.confidence), ("held", run.held)):
        v = np.array(values)[1:, case.scored].T
        out[name] = (v[lost], v[good])
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(prog="benchmarks/loss_detector.py",
                                     description=__doc__.split("\n")[0])
    tracker_cases.add_arguments(parser)
    parser.add_argument("--threshold", type=float, default=0.6)
    args = parser.parse_args(argv)
    tracker_cases.pin(args)
    import numpy as np

    t = args.threshold
    pooled = {}
    for case, source, options in tracker_cases.selected_cases(args):
        samples = scored_samples(case, source, options)
        cells = []
        for name, (lost, good) in samples.items():
            pooled.setdefault(name, ([], []))
            pooled[name][0].append(lost)
            pooled[name][1].append(good)
            low = f"{np.mean(lost < t):.2f}" if len(lost) else "-"
            cells.append(f"{name} lost low {low} good high {np.mean(good >= t):.2f}")
        print(f"{case.name:16s} lost {len(lost):4d} good {len(good):4d}   " + "   ".join(cells),
              flush=True)
    for name, (lost, good) in pooled.items():
        lost, good = np.concatenate(lost), np.concatenate(good)
        print(f"{'all ' + name:16s} lost low {np.mean(lost < t):.3f} good high "
              f"{np.mean(good >= t):.3f} AUC {auc_lower(lost, good):.3f}   (threshold {t})")


if __name__ == "__main__":
    main()
