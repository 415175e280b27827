"""Quick per-clip scoring of the tracker on the bench cases: pck20 / lost on all 16 joints and
on the 14 joints MediaPipe maps (no head_top, no chest), and the tracking fps.

    PYTHONPATH=. python benchmarks/fusion_eval.py [--only walk,wave] [--detector on|fast|off]
        [--clips DIR] [--cpu N] [--json out.json] [--max-frames N] [--seed K --sigma PX]

One process pinned to one CPU with OpenCV at one thread; frames are decoded before timing
(``DecodedClip``), so fps is tracking only; cpu-fps counts this process's CPU time only
(what one free core would give on a machine shared with other work). Scores come from ``core.sample.metrics.score_2d``.
"""

import argparse
import json
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from benchmarks import tracker_cases  # noqa: E402
from core.tracks.options import DETECTORS  # noqa: E402

REAL = ("real-goalkeeper",)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    tracker_cases.add_arguments(parser)
    parser.add_argument("--detector", choices=DETECTORS, default="on")
    parser.add_argument("--json", help="write the per-clip rows here")
    parser.add_argument("--max-frames", type=int, help="track and score only the first N frames")
    parser.add_argument("--seed", type=int, default=0,
                        help="jitter the frame-one markers with this seed (0: as given)")
    parser.add_argument("--sigma", type=float, default=2.0,
                        help="the jitter's standard deviation, px (with --seed)")
    args = parser.parse_args(argv)
    tracker_cases.pin(args)
    import numpy as np

    from core.sample.metrics import score_2d
    from core.body import JOINT_INDEX, JOINTS
    from core.tracks.tracker import make_run

    shared14 = [JOINT_INDEX[n] for n in JOINTS if n not in ("head_top", "chest")]
    rows = []
    for case, source, options in tracker_cases.selected_cases(args):
        start, cpu = time.perf_counter(), time.process_time()
        last = min(args.max_frames, source.frame_count) if args.max_frames else None
        markers = tracker_cases.jittered_markers(case.markers, args.seed, args.sigma)
        run = make_run(source, markers, last=last, detector=args.detector, options=options)
        for _ in run.steps():
            pass
        tracks = run.result()
        seconds = time.perf_counter() - start
        cpu_seconds = time.process_time() - cpu
        n = len(tracks.frames)
        pred = tracks.xy[:n]
        true, visible = case.true_xy[:n], case.visible[:n]
        s16 = score_2d(pred, true, visible, case.scored)
        s14 = score_2d(pred, true, visible, [j for j in case.scored if j in shared14])
        row = {"case": case.name, "pck20": s16["pck20"], "lost": s16["lost"],
               "pck20_14": s14["pck20"], "fps": n / seconds,
               "cpu_fps": n / cpu_seconds,
               "model_runs": getattr(run, "model_runs", 0)}
        rows.append(row)
        print(f"{case.name:18s} pck20 {row['pck20']:.3f}  lost {row['lost']:.3f}  "
              f"pck20/14 {row['pck20_14']:.3f}  {row['fps']:5.1f} fps  "
              f"{row['cpu_fps']:5.1f} cpu-fps  "
              f"model {row['model_runs']}/{n}", flush=True)
    renders = [r for r in rows if r["case"] not in REAL]
    if renders:
        print(f"{'renders mean':18s} pck20 {np.mean([r['pck20'] for r in renders]):.3f}  "
              f"lost {np.mean([r['lost'] for r in renders]):.3f}  "
              f"pck20/14 {np.mean([r['pck20_14'] for r in renders]):.3f}  "
              f"min {min(r['pck20'] for r in renders):.3f}  "
              f"fps {np.mean([r['fps'] for r in renders]):.1f}  "
              f"cpu-fps {np.mean([r['cpu_fps'] for r in renders]):.1f}")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(rows, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
