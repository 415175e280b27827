"""The headless command: ``blender -b -c vidmocap run ...`` (and ``scripts/vidmocap_batch.py``).

    run CLIP --markers M.json --out result.blend [--bvh out.bvh] [--sheet sheet.png]
        [--keyframes K.json]
    run FOLDER --out-dir D [--bvh] [--sheet]
                                        every clip in FOLDER with a markers file beside it:
                                        CASE/clip.* (or CASE/frames/) + CASE/markers.json, or
                                        NAME.ext + NAME.markers.json; writes D/NAME.blend
                                        (+ D/NAME.bvh, D/NAME_sheet.png)
    camera and body, both forms: [--focal-mm F --sensor-mm S | --focal-px F] [--height H]

One clip failing does not stop the others; a summary ends the run. Exit code: 0 when every clip
converted, 1 when any failed, 2 for a bad command line or a folder with no clips.
"""

import argparse
import os
import sys
import time

import bpy

from . import pipeline
from .core_access import core_module, vidmocap_error

MOVIE_EXTENSIONS = (".mp4", ".mov", ".avi", ".mkv", ".webm", ".m4v", ".mpg", ".mpeg", ".ogv")


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # usage errors return 2 instead of exiting Blender mid-run
        raise _UsageError(f"{self.prog}: error: {message}")


class _UsageError(Exception):
    pass


def build_parser():
    parser = _Parser(prog="blender -b -c vidmocap", description="video to a keyed armature")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    p = sub.add_parser("run", help="convert one clip, or every clip of a folder, to .blend files")
    p.add_argument("clip", help="movie file or image folder; or a folder of clips (with --out-dir)")
    p.add_argument("--markers", help="markers.json of the first frame (one clip)")
    p.add_argument("--out", help=".blend to write (one clip)")
    p.add_argument("--out-dir", help="folder for NAME.blend files (folder form)")
    p.add_argument("--bvh", nargs="?", const="", default=None,
                   help="also write a BVH: a path (one clip) or no value (folder form: D/NAME.bvh)")
    p.add_argument("--sheet", nargs="?", const="", default=None,
                   help="also write a PNG of clip frames beside renders from a second camera: "
                        "a path (one clip) or no value (folder form: D/NAME_sheet.png)")
    p.add_argument("--keyframes", help="corrections on later frames (one clip)")
    p.add_argument("--focal-mm", type=float, help="focal length, mm (with --sensor-mm)")
    p.add_argument("--sensor-mm", type=float, help="sensor width, mm")
    p.add_argument("--focal-px", type=float, help="focal length, pixels")
    p.add_argument("--height", type=float, help="subject height, m (default 1.75)")
    return parser


def find_cases(folder):
    """[(name, clip path, markers path)] of the clips in ``folder`` with a markers file beside."""
    def case_in(path):
        if not os.path.isfile(os.path.join(path, "markers.json")):
            return None
        if os.path.isdir(os.path.join(path, "frames")):
            return os.path.join(path, "frames")
        movies = sorted(f for f in os.listdir(path) if f.lower().endswith(MOVIE_EXTENSIONS))
        return os.path.join(path, movies[0]) if movies else None

    own = case_in(folder)
    if own:
        name = os.path.basename(os.path.normpath(folder))
        return [(name, own, os.path.join(folder, "markers.json"))]
    cases = []
    for entry in sorted(os.listdir(folder)):
        path = os.path.join(folder, entry)
        if os.path.isdir(path):
            clip = case_in(path)
            if clip:
                cases.append((entry, clip, os.path.join(path, "markers.json")))
        elif entry.lower().endswith(MOVIE_EXTENSIONS):
            stem = os.path.splitext(entry)[0]
            markers = os.path.join(folder, f"{stem}.markers.json")
            if os.path.isfile(markers):
                cases.append((stem, path, markers))
    return cases


def _jobs(args):
    """[(name, clip, markers, out .blend, bvh, sheet, keyframes)] from the arguments (None: not
    wanted)."""
    if args.markers:
        if not args.out:
            raise _UsageError("run CLIP --markers M.json needs --out result.blend")
        if args.out_dir:
            raise _UsageError("--out-dir is for the folder form (no --markers)")
        name = os.path.splitext(os.path.basename(os.path.normpath(args.clip)))[0]
        if name in ("clip", "frames"):  # a benchmark-style case folder: name it after the folder
            name = os.path.basename(os.path.dirname(os.path.abspath(args.clip))) or name
        return [(name, args.clip, args.markers, args.out, args.bvh or None, args.sheet or None,
                 args.keyframes)]
    if not os.path.isdir(args.clip):
        raise _UsageError(f"{args.clip}: give --markers M.json for one clip, or a folder of clips")
    if not args.out_dir or args.out or args.keyframes:
        raise _UsageError("the folder form takes --out-dir D (and no --out or --keyframes)")
    cases = find_cases(args.clip)
    if not cases:
        raise _UsageError(f"{args.clip}: no clips with a markers file beside them")
    return [(name, clip, markers, os.path.join(args.out_dir, f"{name}.blend"),
             os.path.join(args.out_dir, f"{name}.bvh") if args.bvh is not None else None,
             os.path.join(args.out_dir, f"{name}_sheet.png") if args.sheet is not None else None,
             None)
            for name, clip, markers in cases]


def main(argv, *, stream=None):
    """Run the command on ``argv`` (the arguments after ``vidmocap``); returns the exit code."""
    out = stream or sys.stdout
    try:
        args = build_parser().parse_args(argv)
        if args.focal_px is not None and args.focal_mm is not None:
            raise _UsageError("give --focal-mm with --sensor-mm, or --focal-px, not both")
        jobs = _jobs(args)
    except _UsageError as err:
        print(f"vidmocap: {err}", file=out)
        return 2
    except SystemExit as exit_:  # --help
        return int(exit_.code or 0)
    error_type = vidmocap_error()
    progress_type = core_module("progress").StderrProgress
    results = []
    for name, clip, markers, blend, bvh, sheet, keyframes in jobs:
        start = time.monotonic()
        print(f"vidmocap: {name}: {clip}", file=out, flush=True)
        try:
            summary = pipeline.convert(
                bpy.context, clip, markers, blend, name=name, bvh_path=bvh, sheet_path=sheet,
                keyframes_path=keyframes, height_m=args.height, focal_mm=args.focal_mm,
                sensor_mm=args.sensor_mm, focal_px=args.focal_px,
                progress=progress_type(f"track {name}"))
        except error_type as err:
            results.append((name, False, str(err), time.monotonic() - start))
        except Exception as err:  # noqa: BLE001 - one clip failing must not stop the rest
            results.append((name, False, f"{type(err).__name__}: {err}", time.monotonic() - start))
        else:
            text = (f"{summary['frames']} frames, focal {summary['focal_px']:.0f} px, "
                    f"{summary['disabled']} lost joint-frames -> "
                    + ", ".join(p for p in (blend, bvh, sheet) if p))
            results.append((name, True, text, time.monotonic() - start))
    failed = sum(not ok for _n, ok, _t, _s in results)
    print(f"vidmocap: {len(results)} clip(s): {len(results) - failed} converted, {failed} failed",
          file=out)
    for name, ok, text, seconds in results:
        print(f"  {'ok    ' if ok else 'FAILED'}  {name}  ({seconds:.1f} s)  {text}", file=out)
    out.flush()
    return 1 if failed else 0


_handle = None


def after_register():
    global _handle
    _handle = bpy.utils.register_cli_command("vidmocap", main)


def before_unregister():
    global _handle
    if _handle is not None:
        bpy.utils.unregister_cli_command(_handle)
        _handle = None


CLASSES = ()
