"""Batch throughput: a folder of synthetic clips, serial against a local Dask cluster.

    python benchmarks/batch_throughput.py [--clips 12] [--workers 2] [--frames 30]
                                          [--size 480x270] [--work /tmp/batch_bench]

Renders ``--clips`` clips (core.sample: walk, run and wave in turn, each its own seed and
camera), converts them with ``python -m core batch`` serially and with ``--workers N`` (fresh
output folders, the same options), checks that both wrote the same bytes, and prints:
- wall time of each run, and the speed-up serial / cluster;
- the scheduler overhead per clip: on each worker, the idle gap between the end of one clip's
  task and the start of its next (core.batch.tasks results' "started" / "ended"), averaged over the
  clips; and, for scale, the cluster's start-up and shut-down;
- the machine's load average before and after (shared machines skew every number).
"""

import argparse
import json
import os
import shutil
import subprocess
import sys
import time

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)

from core.sample import render_case  # noqa: E402

MOTIONS = ("walk", "run", "wave")


def make_clips(folder, n_clips, *, n_frames=12, image_size=(320, 180), first_seed=0):
    """Render ``n_clips`` benchmark-format case folders clip_00 ... into ``folder``; returns
    their paths. Clip i: MOTIONS[i % 3], seed first_seed + i; focal length 35 mm on a 36 mm
    sensor (render_case's default, 0.972 W pixels)."""
    paths = []
    for i in range(n_clips):
        case = render_case(os.path.join(folder, f"clip_{i:02d}"), motion=MOTIONS[i % len(MOTIONS)],
                           n_frames=n_frames, image_size=image_size, seed=first_seed + i)
        paths.append(os.path.dirname(case.clip_path))
    return paths


def _load():
    return os.getloadavg()


def run_batch(folder, out_dir, extra):
    env = dict(os.environ, PYTHONPATH=REPO + os.pathsep + os.environ.get("PYTHONPATH", ""))
    start = time.monotonic()
    proc = subprocess.run([sys.executable, "-m", "core", "batch", folder, "--out-dir", out_dir]
                          + extra, cwd=REPO, env=env, capture_output=True, text=True)
    wall = time.monotonic() - start
    if proc.returncode != 0:
        sys.exit(f"batch {' '.join(extra)} failed ({proc.returncode}):\n{proc.stdout}\n"
                 f"{proc.stderr}")
    with open(os.path.join(out_dir, "batch.json"), encoding="utf-8") as f:
        report = json.load(f)
    return wall, report


def cluster_start_s(workers):
    """Seconds to start and stop a local cluster of ``workers`` processes with no work."""
    code = ("import logging, time\n"
            "from distributed import Client, LocalCluster\n"
            "if __name__ == '__main__':\n"
            "    t = time.monotonic()\n"
            f"    c = LocalCluster(n_workers={workers}, threads_per_worker=1, processes=True, "
            "host='127.0.0.1', dashboard_address=None, silence_logs=logging.ERROR)\n"
            "    Client(c).close(); c.close()\n"
            "    print(time.monotonic() - t)\n")
    start = time.monotonic()
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return float(out.stdout.strip().splitlines()[-1]), time.monotonic() - start


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--clips", type=int, default=12)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--frames", type=int, default=30)
    parser.add_argument("--size", default="480x270")
    parser.add_argument("--work", default="/tmp/batch_bench")
    args = parser.parse_args()
    w, h = (int(v) for v in args.size.split("x"))
    shutil.rmtree(args.work, ignore_errors=True)
    clips = os.path.join(args.work, "clips")
    load_before = _load()
    make_clips(clips, args.clips, n_frames=args.frames, image_size=(w, h))
    serial_s, serial = run_batch(clips, os.path.join(args.work, "serial"), [])
    cluster_s, cluster = run_batch(clips, os.path.join(args.work, "cluster"),
                                   ["--workers", str(args.workers)])
    start_s, _process_s = cluster_start_s(args.workers)
    load_after = _load()
    same = all(open(os.path.join(args.work, "serial", f), "rb").read()
               == open(os.path.join(args.work, "cluster", f), "rb").read()
               for r in serial["clips"] for f in r["files"])
    task_s = [r["seconds"] for r in cluster["clips"]]
    busy_s = cluster["seconds"] - start_s
    gaps = []
    for worker in {r["worker"] for r in cluster["clips"]}:
        runs = sorted((r["started"], r["ended"]) for r in cluster["clips"]
                      if r["worker"] == worker)
        gaps += [b[0] - a[1] for a, b in zip(runs, runs[1:])]
    overhead = sum(gaps) / len(gaps) if gaps else float("nan")
    print(f"{args.clips} clips of {args.frames} frames at {w}x{h}")
    print(f"serial:             {serial_s:6.1f} s wall ({serial['seconds']:.1f} s in the batch, "
          f"{sum(r['seconds'] for r in serial['clips']) / args.clips:.2f} s per clip)")
    print(f"--workers {args.workers}:        {cluster_s:6.1f} s wall ({cluster['seconds']:.1f} s "
          f"in the batch, of it {start_s:.1f} s cluster start-up and shut-down)")
    print(f"speed-up:           {serial_s / cluster_s:6.2f} (wall), "
          f"{serial['seconds'] / busy_s:.2f} (without the cluster's start-up)")
    print(f"per-clip task time on the cluster: mean {sum(task_s) / len(task_s):.2f} s "
          f"(serial {sum(r['seconds'] for r in serial['clips']) / args.clips:.2f} s)")
    print(f"scheduler overhead: {overhead:.3f} s per clip (mean gap between a worker's "
          f"clips, {len(gaps)} gaps, max {max(gaps, default=float('nan')):.3f} s)")
    print(f"outputs identical:  {same}")
    print(f"load average before {load_before[0]:.2f} {load_before[1]:.2f}, after "
          f"{load_after[0]:.2f} {load_after[1]:.2f} (1 and 5 min)")


if __name__ == "__main__":
    main()
