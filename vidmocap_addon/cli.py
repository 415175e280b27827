"""The headless command: ``blender -b -c vidmocap run ...`` (and ``scripts/vidmocap_batch.py``).

    run CLIP --markers M.json --out result.blend [--bvh out.bvh] [--fbx out.fbx]
        [--sheet sheet.png] [--keyframes K.json] [--tracks tracks.json]
    run FOLDER --out-dir D [--bvh] [--fbx] [--sheet]
                                        every clip in FOLDER with a markers file beside it:
                                        CASE/clip.* (or CASE/frames/) + CASE/markers.json, or
                                        NAME.ext + NAME.markers.json; writes D/NAME.blend
                                        (+ D/NAME.bvh, D/NAME.fbx, D/NAME_sheet.png)
    camera and body, both forms: [--focal-mm F --sensor-mm S | --focal-px F] [--height H]
    feet and retargeting, both forms: [--no-foot-contact]
        [--retarget FILE.blend:ARMATURE [--in-place]]
                                        append ARMATURE from FILE.blend into each result and
                                        bake the motion onto it; --bvh / --fbx then write that
                                        rig instead of the VidMocap skeleton

One clip failing does not stop the others; a summary ends the run. Exit code: 0 when every clip
converted, 1 when any failed, 2 for a bad command line (for one clip: a clip Blender cannot
decode, markers or keyframes that do not read or fit it; a --retarget rig that cannot be loaded)
or a folder with no clips.
"""

import argparse
import os
import sys
import time

import bpy

from . import export, pipeline
from .core_access import core_module, vidmocap_error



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
    p.add_argument("--fbx", nargs="?", const="", default=None,
                   help="also write an FBX (the retargeted rig with --retarget, else the "
                        "VidMocap skeleton and its body): a path (one clip) or no value "
                        "(folder form: D/NAME.fbx)")
    p.add_argument("--retarget", metavar="FILE.blend:ARMATURE",
                   help="retarget onto armature ARMATURE appended from FILE.blend (kept in the "
                        "result .blend, the motion baked into one Action)")
    p.add_argument("--in-place", action="store_true",
                   help="with --retarget: drop the rig's horizontal root travel")
    p.add_argument("--no-foot-contact", dest="foot_contact", action="store_false",
                   help="keep the raw solve: do not pin planted feet (skeleton and rig)")
    p.add_argument("--keyframes", help="corrections on later frames (one clip)")
    p.add_argument("--tracks", help="use this tracks.json of the clip (python -m core track) "
                                    "instead of tracking it (one clip)")
    p.add_argument("--focal-mm", type=float, help="focal length, mm (with --sensor-mm)")
    p.add_argument("--sensor-mm", type=float, help="sensor width, mm")
    p.add_argument("--focal-px", type=float, help="focal length, pixels")
    p.add_argument("--height", type=float, help="subject height, m (default 1.75)")
    return parser


def find_cases(folder):
    """[(name, clip path, markers path)] of the clips in ``folder`` with a markers file beside
    (core.batch.tasks.find_clips: the same rule as ``python -m core batch``)."""
    return core_module("batch.tasks").find_clips(folder)


# option, its file in the folder form (D/NAME + this), the ending its file name must have
SIDE_OUTPUTS = (("bvh", ".bvh", ".bvh"), ("fbx", ".fbx", ".fbx"), ("sheet", "_sheet.png", ".png"))


def _jobs(args):
    """[{name, clip, markers, blend, bvh, fbx, sheet, keyframes}] from the arguments (None: not
    wanted)."""
    given = {option: getattr(args, option) for option, _file, _ending in SIDE_OUTPUTS}
    if args.markers:
        if not args.out:
            raise _UsageError("run CLIP --markers M.json needs --out result.blend")
        if args.out_dir:
            raise _UsageError("--out-dir is for the folder form (no --markers)")
        for option, _file, ending in SIDE_OUTPUTS:
            if given[option] == "":
                raise _UsageError(f"--{option} needs a file name for one clip")
            if given[option] and not given[option].lower().endswith(ending):
                raise _UsageError(f"--{option} {given[option]}: the file name must end in "
                                  f"{ending}")
        name = os.path.splitext(os.path.basename(os.path.normpath(args.clip)))[0]
        if name in ("clip", "frames"):  # a benchmark-style case folder: name it after the folder
            name = os.path.basename(os.path.dirname(os.path.abspath(args.clip))) or name
        return [dict(name=name, clip=args.clip, markers=args.markers, blend=args.out,
                     keyframes=args.keyframes, tracks=args.tracks, **given)]
    if not os.path.isdir(args.clip):
        raise _UsageError(f"{args.clip}: give --markers M.json for one clip, or a folder of clips")
    if not args.out_dir or args.out or args.keyframes or args.tracks:
        raise _UsageError("the folder form takes --out-dir D (and no --out, --keyframes or "
                          "--tracks)")
    for option, file, _ending in SIDE_OUTPUTS:
        if given[option]:
            raise _UsageError(f"--{option} takes no file name in the folder form (it writes "
                              f"D/NAME{file})")
    cases = find_cases(args.clip)
    if not cases:
        raise _UsageError(f"{args.clip}: no clips with a markers file beside them")
    return [dict(name=name, clip=clip, markers=markers, keyframes=None, tracks=None,
                 blend=os.path.join(args.out_dir, f"{name}.blend"),
                 **{option: (os.path.join(args.out_dir, name + file)
                             if given[option] is not None else None)
                    for option, file, _ending in SIDE_OUTPUTS})
            for name, clip, markers in cases]


def _rig(args):
    """(FILE.blend, ARMATURE) of --retarget, checked by loading it once (then removed again);
    None without --retarget. Raises _UsageError."""
    if args.retarget is None:
        if args.in_place:
            raise _UsageError("--in-place needs --retarget FILE.blend:ARMATURE")
        return None
    try:
        path, name = pipeline.parse_rig_spec(args.retarget)
        export.load_armature(path, name, bpy.context.scene)
    except vidmocap_error() as err:
        raise _UsageError(str(err)) from None
    finally:
        pipeline.reset_file()
    return path, name


def main(argv, *, stream=None):
    """Run the command on ``argv`` (the arguments after ``vidmocap``); returns the exit code."""
    out = stream or sys.stdout
    try:
        args = build_parser().parse_args(argv)
        if args.focal_px is not None and args.focal_mm is not None:
            raise _UsageError("give --focal-mm with --sensor-mm, or --focal-px, not both")
        jobs = _jobs(args)
        if args.markers:  # one clip: unreadable input is a bad command line, found before work
            job = jobs[0]
            try:
                pipeline.check_inputs(job["clip"], job["markers"], job["keyframes"])
            except vidmocap_error() as err:
                raise _UsageError(str(err)) from None
        rig = _rig(args)
    except _UsageError as err:
        print(f"vidmocap: {err}", file=out)
        return 2
    except SystemExit as exit_:  # --help
        return int(exit_.code or 0)
    error_type = vidmocap_error()
    progress_type = core_module("progress").StderrProgress
    results = []
    for job in jobs:
        name = job["name"]
        start = time.monotonic()
        print(f"vidmocap: {name}: {job['clip']}", file=out, flush=True)
        try:
            summary = pipeline.convert(
                bpy.context, job["clip"], job["markers"], job["blend"], name=name,
                bvh_path=job["bvh"], fbx_path=job["fbx"], sheet_path=job["sheet"],
                keyframes_path=job["keyframes"], tracks_path=job["tracks"],
                height_m=args.height, focal_mm=args.focal_mm,
                sensor_mm=args.sensor_mm, focal_px=args.focal_px,
                foot_contact=args.foot_contact, rig=rig, in_place=args.in_place,
                progress=progress_type(f"track {name}"))
        except error_type as err:
            results.append((name, False, str(err), time.monotonic() - start))
        except Exception as err:  # noqa: BLE001 - one clip failing must not stop the rest
            results.append((name, False, f"{type(err).__name__}: {err}", time.monotonic() - start))
        else:
            notes = [f"{summary['frames']} frames", f"focal {summary['focal_px']:.0f} px",
                     f"{summary['disabled']} lost joint-frames"]
            if args.foot_contact:
                notes.append(f"{summary['planted']} planted foot-frames")
            if summary["target"]:
                notes.append(f"retargeted onto {summary['target']}")
            text = (", ".join(notes) + " -> "
                    + ", ".join(job[k] for k in ("blend", "bvh", "fbx", "sheet") if job[k]))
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
