"""``batch`` command of ``python -m core``: every clip of a folder, serially or over a Dask cluster.

    batch FOLDER --out-dir D [--workers N | --scheduler tcp://HOST:8786]
          [--blend] [--bvh] [--fbx] [--retarget FILE.blend:ARMATURE [--in-place]]
          [--no-foot-contact] [--blender BINARY] [--focal-mm F --sensor-mm S | --focal-px F]
          [--height H]

FOLDER holds clips with markers beside them (CASE/clip.mp4 or CASE/frames/ + CASE/markers.json,
or NAME.mp4 + NAME.markers.json). Each clip writes D/NAME.tracks.json, D/NAME.skeleton.json and
the asked outputs (core.batch.tasks); a clip already converted with the same inputs and options is
skipped, so rerunning the command after a crash resumes. One progress line on stderr, a summary
table on stdout, D/batch.json. Exit code: 0 every clip converted (or up to date), 1 any failed,
2 a bad command line (nothing is run), 130 interrupted (finished clips complete, the rest left
as they were).
"""

import datetime
import importlib.util
import os
import sys
import tempfile
import time

from ..errors import VidmocapError


def _check_out_dir(path):
    if os.path.exists(path) and not os.path.isdir(path):
        raise VidmocapError(f"--out-dir {path}: is a file, not a folder")
    try:
        os.makedirs(path, exist_ok=True)
        with tempfile.TemporaryFile(dir=path):
            pass
    except OSError as err:
        raise VidmocapError(f"--out-dir {path}: cannot write there ({err.strerror})") from None


def check_args(args):
    """The batch's clips [(name, clip, markers)] once every option is checked (before any work);
    raises VidmocapError naming the bad option."""
    from ..batch.tasks import find_clips, rig_file
    from .solve import check_solve_options

    if args.workers is not None and args.workers < 1:
        raise VidmocapError(f"--workers {args.workers}: give 1 or more worker processes")
    if args.scheduler is not None and "://" not in args.scheduler:
        raise VidmocapError(f"--scheduler {args.scheduler}: give the scheduler's address, "
                            "e.g. tcp://HOST:8786")
    if (args.workers or args.scheduler) and importlib.util.find_spec("distributed") is None:
        raise VidmocapError("--workers and --scheduler need Dask: pip install -e \".[cluster]\" "
                            "(or pip install \"dask[distributed]\")")
    check_solve_options(args)
    if args.in_place and not args.retarget:
        raise VidmocapError("--in-place needs --retarget FILE.blend:ARMATURE")
    if args.retarget:
        rig = rig_file(args.retarget)
        if not os.path.isfile(rig):
            raise VidmocapError(f"--retarget {args.retarget}: no such file {rig}")
    if args.blender and not (args.blend or args.fbx or args.retarget):
        raise VidmocapError("--blender is for the Blender outputs (--blend, --fbx, --retarget)")
    if not os.path.isdir(args.folder):
        raise VidmocapError(f"{args.folder}: not a folder of clips")
    clips = find_clips(args.folder)
    if not clips:
        raise VidmocapError(f"{args.folder}: no clips with a markers file beside them "
                            "(CASE/clip.mp4 + CASE/markers.json, or NAME.mp4 + NAME.markers.json)")
    names = [name for name, _clip, _markers in clips]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise VidmocapError(f"{args.folder}: two clips are named {twice[0]!r} (a folder and a "
                            "movie file); rename one")
    _check_out_dir(args.out_dir)
    return clips


def summary_lines(results):
    """The summary table: clip, frames, status, seconds, then the reason or the worker."""
    rows = [("clip", "frames", "status", "seconds", "")]
    for r in results:
        rows.append((r["clip"], "-" if r["frames"] is None else str(r["frames"]), r["status"],
                     "-" if r["seconds"] is None else f"{r['seconds']:.1f}",
                     r["reason"] or (f"on {r['worker']}" if r.get("worker") else "")))
    widths = [max(len(row[k]) for row in rows) for k in range(4)]
    return ["  ".join(cell.ljust(w) if k != 1 and k != 3 else cell.rjust(w)
                      for k, (cell, w) in enumerate(zip(row[:4], widths))) + "  " + row[4]
            for row in rows]


def batch_command(args):
    from ..io.atomic import write_json
    from ..batch.tasks import manifest_frames, plan_jobs, remove_partials, up_to_date
    from ..batch.engine import open_engine, run_batch
    from ..progress import StderrProgress

    clips = check_args(args)
    jobs = plan_jobs(clips, args.out_dir, blend=args.blend, bvh=args.bvh, fbx=args.fbx,
                     retarget=args.retarget, in_place=args.in_place,
                     foot_contact=args.foot_contact, focal_mm=args.focal_mm,
                     sensor_mm=args.sensor_mm, focal_px=args.focal_px, height_m=args.height,
                     blender=args.blender, detector=args.detector)
    names = {job["name"] for job in jobs}
    remove_partials(args.out_dir, names)  # staging left by a run that was killed
    todo = [job for job in jobs if not up_to_date(job)]
    if not todo:
        print(f"vidmocap: batch: all {len(jobs)} clips in {args.out_dir} are up to date; "
              "nothing to do")
        return 0
    if len(todo) < len(jobs):
        print(f"vidmocap: batch: {len(jobs) - len(todo)} of {len(jobs)} clips up to date; "
              f"converting the other {len(todo)}")
    engine = (f"scheduler {args.scheduler}" if args.scheduler
              else f"local cluster of {args.workers} processes" if args.workers else "serial")
    bar = StderrProgress("batch")
    started = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
    start = time.monotonic()
    try:
        with open_engine(workers=args.workers, scheduler=args.scheduler) as client:
            results = run_batch(todo, client=client, progress=lambda done, total, failed: bar(
                done, total, f"clips, {failed} failed"))
    except KeyboardInterrupt:
        if not args.scheduler:  # a remote cluster's running clips finish whole on their own
            remove_partials(args.out_dir, names)
        print("vidmocap: batch interrupted: clips that finished are complete; the others are "
              "left as they were (run the same command again to resume)", file=sys.stderr)
        return 130
    remove_partials(args.out_dir, names)  # from workers that died mid-clip
    by_name = {r["clip"]: r for r in results}
    table = [by_name.get(job["name"]) or {"clip": job["name"], "status": "up to date",
                                          "frames": manifest_frames(job), "seconds": None,
                                          "reason": None, "worker": None, "files": []}
             for job in jobs]
    failed = sum(r["status"] == "failed" for r in table)
    converted = sum(r["status"] == "converted" for r in table)
    report = os.path.join(args.out_dir, "batch.json")
    write_json(report, {"folder": os.path.abspath(args.folder),
                        "out_dir": os.path.abspath(args.out_dir), "engine": engine,
                        "started": started, "seconds": round(time.monotonic() - start, 3),
                        "converted": converted, "failed": failed,
                        "up_to_date": len(table) - converted - failed, "clips": table},
               indent=1)
    for line in summary_lines(table):
        print(line.rstrip())
    print(f"vidmocap: batch: {len(table)} clips: {converted} converted, {failed} failed, "
          f"{len(table) - converted - failed} up to date ({engine}, "
          f"{time.monotonic() - start:.1f} s) -> {report}")
    return 1 if failed else 0


def add_parsers(sub):
    from .common import add_detector_argument
    from .solve import add_camera_arguments

    p = sub.add_parser("batch", help="convert every clip of a folder, serially or over a Dask "
                                     "cluster (resumes: converted clips are skipped)")
    p.add_argument("folder", help="folder of clips with markers beside them")
    p.add_argument("--out-dir", required=True, help="folder for the outputs (every worker must "
                                                    "reach it at the same path)")
    engine = p.add_mutually_exclusive_group()
    engine.add_argument("--workers", type=int, help="run on a local Dask cluster of N processes")
    engine.add_argument("--scheduler", help="run on an existing Dask cluster, e.g. "
                                            "tcp://HOST:8786")
    p.add_argument("--blend", action="store_true", help="also write D/NAME.blend (Blender)")
    p.add_argument("--bvh", action="store_true", help="also write D/NAME.bvh")
    p.add_argument("--fbx", action="store_true", help="also write D/NAME.fbx (Blender)")
    p.add_argument("--retarget", metavar="FILE.blend:ARMATURE",
                   help="bake the motion onto ARMATURE from FILE.blend (Blender; --bvh and "
                        "--fbx then write that rig)")
    p.add_argument("--in-place", action="store_true",
                   help="with --retarget: drop the rig's horizontal root travel")
    p.add_argument("--no-foot-contact", dest="foot_contact", action="store_false",
                   help="Blender outputs: keep the raw solve, do not pin planted feet")
    p.add_argument("--blender", metavar="BINARY",
                   help="Blender binary for the Blender outputs on the workers (default: the "
                        "bpy module)")
    add_camera_arguments(p)
    add_detector_argument(p)
    p.set_defaults(handler=batch_command)
