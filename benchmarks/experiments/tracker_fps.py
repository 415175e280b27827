"""Our tracker's speed on one CPU, and where a frame's time goes.

    python benchmarks/experiments/tracker_fps.py [--clips ../shared/bench/clips] [--only NAME,...]
                                     [--repeats 5] [--options '{...}'] [--cpu N]

Tracks every clip ``--repeats`` times from its frame-one markers (frames decoded beforehand,
as run.py's worker does) and prints per clip the CPU frames per second (frames after the first
over the process's CPU time of ``track_clip``, ``time.process_time``): the best and the median
repeat, then the CPU milliseconds per frame of the best repeat split into the working image
(crop, blur, colours, foreground probability), the optical flow, the 14 block searches and the
rest (Kalman filters, adaptation, bookkeeping). CPU time is less disturbed than wall time by
other work on a shared machine, but still is: compare builds by alternating runs. The process
pins itself to one CPU (the last one by default), OpenCV to one thread.
"""

import argparse
import os
import sys
import time

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, REPO)

from benchmarks import tracker_cases  # noqa: E402

STAGES = ("working image", "optical flow", "block searches")


def timed_run_class():
    """A TrackingRun that adds the CPU seconds of its per-frame stages to ``self.seconds``."""
    from core.tracks.tracker import TrackingRun

    def timed(name, method):
        def wrapper(self, *args, **kwargs):
            start = time.process_time()
            try:
                return method(self, *args, **kwargs)
            finally:
                self.seconds[name] += time.process_time() - start
        return wrapper

    class TimedRun(TrackingRun):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            self.seconds = dict.fromkeys(STAGES, 0.0)

        working_image = timed(STAGES[0], TrackingRun.working_image)
        flow_offsets = timed(STAGES[1], TrackingRun.flow_offsets)
        measure = timed(STAGES[2], TrackingRun.measure)

    return TimedRun


def main(argv=None):
    parser = argparse.ArgumentParser(prog="benchmarks/tracker_fps.py",
                                     description=__doc__.split("\n")[0])
    tracker_cases.add_arguments(parser)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args(argv)
    tracker_cases.pin(args)
    import numpy as np

    run_class = timed_run_class()
    print("clip: CPU fps best / median | ms per frame (best repeat): total = "
          + " + ".join(STAGES) + " + rest")
    for case, source, options in tracker_cases.selected_cases(args):
        fps, splits = [], []
        for _ in range(args.repeats):
            run = run_class(source, case.markers, options=options)
            start = time.process_time()
            for _done in run.steps():
                pass
            run.result()
            seconds = time.process_time() - start
            frames = len(run.frames) - 1
            fps.append(frames / seconds)
            splits.append([1e3 * seconds / frames]
                          + [1e3 * run.seconds[name] / frames for name in STAGES])
        best = splits[int(np.argmax(fps))]
        parts = " + ".join(f"{v:.2f}" for v in best[1:])
        print(f"{case.name:16s} {max(fps):6.1f} / {np.median(fps):6.1f} | {best[0]:.2f} = "
              f"{parts} + {best[0] - sum(best[1:]):.2f}", flush=True)


if __name__ == "__main__":
    main()
