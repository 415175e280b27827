"""The correction workflow: how far artist keyframes (from the ground truth) carry the tracker.

    python benchmarks/corrections.py [--clips ../shared/bench/clips] [--only NAME,...]
                                     [--every 30,15] [--rounds 12] [--target 0.98]
                                     [--within 4] [--detector on|off]
                                     [--options '{...}'] [--write DIR] [--cpu N]

For every bench case it simulates two artists, both keying true joints from gt.json:
- *every N frames*: all 16 joints keyed on frames 1 + N, 1 + 2N, ... (one run per N);
- *the reviewing artist*: tracks, looks at the result and finds the first frame where some
  scored joint is more than 0.5 torso lengths off (``core.sample.metrics.LOST_THRESHOLD``), keys the
  joints that are off there, re-tracks; once nothing is that far off, the same with 0.2 torso
  lengths (the pck20 threshold); until the clip's pck20 reaches ``--target`` or ``--rounds``
  rounds are done. Keys accumulate over the rounds.
Printed per case: pck20 / lost without keyframes, with the keyframes every N, and the reviewing
artist's pck20 / lost after each round with the keyed joint count so far, how many keyed
joints (and keyed frames) it took to reach the target ("-" when the cap came first), and the
pck20 after ``--within`` rounds against the target (issue 12: >= 0.98 within 4 rounds on every
render case). ``--detector`` picks our tracker: on (fused with the landmark model, the default)
or off (the paper's tracker alone).
Scores are ``core.sample.metrics.score_2d`` (the definitions of score.py). --write DIR writes each
case's final keyframes (the format ``python -m core track --keyframes`` reads) and tracks, so
score.py and the command line can be checked against the numbers printed here.
"""

import argparse
import os
import sys

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)

from benchmarks import tracker_cases  # noqa: E402


def keyframes_document(case, keys):
    """keys {frame: {joint name: (x, y)}} as the keyframes file of ``core.io.formats.read_keyframes``."""
    return {"image_size": list(case.image_size),
            "keyframes": [{"frame": int(frame),
                           "joints": {name: [float(x), float(y)] for name, (x, y) in
                                      sorted(points.items())}}
                          for frame, points in sorted(keys.items())]}


def true_keys(case, frame, joints):
    """{joint name: (x, y)} of the truth on one frame (1-based) for joint indices ``joints``."""
    from core.body import JOINTS
    row = int(frame) - int(case.frames[0])
    return {JOINTS[j]: tuple(case.true_xy[row, j]) for j in joints}


def score(case, tracks):
    """pck20, lost and the errors (scored joints, frames 2..N) in torso lengths of one run."""
    from benchmarks.cases import prediction_xy
    from core.sample.metrics import normalised_errors, score_2d
    pred = prediction_xy(tracks, case)
    scores = score_2d(pred, case.true_xy, case.visible, case.scored)
    return scores["pck20"], scores["lost"], normalised_errors(pred, case.true_xy, case.scored)


def every_n_keys(case, n):
    """All 16 true joints keyed on frames 1 + n, 1 + 2n, ... of the case."""
    from core.body import JOINTS
    first = int(case.frames[0])
    return {int(f): true_keys(case, f, range(len(JOINTS)))
            for f in case.frames if int(f) > first and (int(f) - first) % n == 0}


def review_round(case, errors, keys):
    """The reviewing artist's next correction: (frame, {joint name: (x, y)}) or None.

    errors: (scored joints, F - 1) torso lengths of the last run (frames 2..N). The first frame
    with a scored joint over 0.5 torso off, else over 0.2, keyed with those joints; joints
    already keyed on that frame are skipped (a key is met exactly).
    """
    from core.sample.metrics import LOST_THRESHOLD, PCK20_THRESHOLD
    from core.body import JOINTS
    for threshold in (LOST_THRESHOLD, PCK20_THRESHOLD):
        for column in range(errors.shape[1]):
            frame = int(case.frames[column + 1])
            off = [case.scored[i] for i in range(errors.shape[0])
                   if errors[i, column] > threshold
                   and JOINTS[case.scored[i]] not in keys.get(frame, {})]
            if off:
                return frame, true_keys(case, frame, off)
    return None


def tracker_for(detector):
    """core.tracks.tracker.track_clip with ``detector`` bound (benchmarks.worker.detector_tracker)."""
    from benchmarks.worker import detector_tracker
    return detector_tracker(detector)


def pck20_within(review, rounds):
    """pck20 after at most ``rounds`` review rounds (the last row when the review stopped early)."""
    return review[min(rounds, len(review) - 1)][2]


def run_case(case, source, options, every, rounds, target, track_clip=None):
    """One case's rows: {"none": (pck20, lost), "every": {n: (pck20, lost)}, "review": [...],
    "keys": the reviewing artist's final keys}; review rows are (keyed joints, keyed frames,
    pck20, lost) after each round, round 0 without keyframes. track_clip: the tracker
    (default: core.tracks.tracker.track_clip as it is)."""
    if track_clip is None:
        from core.tracks.tracker import track_clip

    def tracked(keys):
        names = {f: dict(p) for f, p in keys.items()}
        return score(case, track_clip(source, case.markers, keyframes=names or None,
                                      options=options))

    pck20, lost, errors = tracked({})
    out = {"none": (pck20, lost), "every": {}, "review": [(0, 0, pck20, lost)], "keys": {}}
    for n in every:
        p, lo, _e = tracked(every_n_keys(case, n))
        out["every"][n] = (p, lo)
    keys = {}
    for _round in range(rounds):
        if pck20 >= target:
            break
        step = review_round(case, errors, keys)
        if step is None:
            break
        frame, points = step
        keys.setdefault(frame, {}).update(points)
        pck20, lost, errors = tracked(keys)
        out["review"].append((sum(len(p) for p in keys.values()), len(keys), pck20, lost))
    out["keys"] = keys
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(prog="benchmarks/corrections.py",
                                     description=__doc__.split("\n")[0])
    tracker_cases.add_arguments(parser)
    parser.add_argument("--every", default="30,15", help="keyframe spacings N, comma-separated")
    parser.add_argument("--rounds", type=int, default=12, help="the reviewing artist's cap")
    parser.add_argument("--target", type=float, default=0.98, help="pck20 the artist aims for")
    parser.add_argument("--within", type=int, default=4,
                        help="report the pck20 reached within this many rounds")
    parser.add_argument("--detector", choices=("on", "off"), default="on",
                        help="our tracker with the landmark model (on) or the paper's alone (off)")
    parser.add_argument("--write", help="folder for each case's keyframes and tracks")
    args = parser.parse_args(argv)
    tracker_cases.pin(args)
    import numpy as np

    from core.errors import VidmocapError
    from core.io.formats import write_json, write_tracks

    try:
        track_clip = tracker_for(args.detector)
    except VidmocapError as err:
        parser.exit(2, f"benchmarks/corrections.py: error: {err}\n")

    every = [int(n) for n in args.every.split(",") if n.strip()]
    summary = []
    for case, source, options in tracker_cases.selected_cases(args):
        out = run_case(case, source, options, every, args.rounds, args.target, track_clip)
        p0, l0 = out["none"]
        cells = [f"none {p0:.3f} / {l0:.3f}"]
        cells += [f"every {n}: {p:.3f} / {lo:.3f}" for n, (p, lo) in out["every"].items()]
        print(f"{case.name:16s} " + "   ".join(cells), flush=True)
        history = "  ".join(f"{k}:{p:.3f}/{lo:.3f}" for k, _f, p, lo in out["review"][1:])
        k, f, p, lo = out["review"][-1]
        reached = p >= args.target
        print(f"{'':16s} review (keyed joints: pck20/lost): {history or '-'}", flush=True)
        print(f"{'':16s} target {args.target}: "
              + (f"{k} keyed joints on {f} frames" if reached else
                 f"- (after {len(out['review']) - 1} rounds: {p:.3f} / {lo:.3f}, {k} joints)"),
              flush=True)
        within = pck20_within(out["review"], args.within)
        print(f"{'':16s} within {args.within} rounds: pck20 {within:.3f} "
              f"({'met' if within >= args.target else 'not met'})", flush=True)
        summary.append([p0, l0] + [v for n in every for v in out["every"][n]]
                       + [within, p, lo, k])
        if args.write:
            folder_out = os.path.join(args.write, case.name)
            os.makedirs(folder_out, exist_ok=True)
            keys_path = os.path.join(folder_out, "keyframes.json")
            write_json(keys_path, keyframes_document(case, out["keys"]))
            write_tracks(os.path.join(folder_out, "tracks.json"),
                         track_clip(source, case.markers, keyframes=out["keys"] or None,
                                    options=options))
    mean = np.mean(summary, axis=0)
    cells = [f"none {mean[0]:.3f} / {mean[1]:.3f}"]
    cells += [f"every {n}: {mean[2 + 2 * i]:.3f} / {mean[3 + 2 * i]:.3f}"
              for i, n in enumerate(every)]
    cells.append(f"within {args.within} rounds {mean[-4]:.3f}")
    cells.append(f"review {mean[-3]:.3f} / {mean[-2]:.3f}, {mean[-1]:.1f} keyed joints")
    print(f"{'mean':16s} " + "   ".join(cells)
          + f"   (detector {args.detector}, options {args.options})")


if __name__ == "__main__":
    main()
