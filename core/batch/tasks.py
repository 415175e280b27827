"""A folder of clips as independent, idempotent per-clip tasks (the engine is core.batch.engine).

    find_clips(folder) -> [(name, clip path, markers path)]
    plan_jobs(clips, out_dir, **settings) -> [job]   job: the keyword arguments of convert_clip
    up_to_date(job) -> bool                          its outputs there, newer than its inputs
    convert_clip(**job) -> result dict               track, solve, the Blender outputs

Outputs of clip NAME, all in ``out_dir`` (a folder every worker reaches): NAME.tracks.json,
NAME.skeleton.json, and as asked NAME.bvh, NAME.blend, NAME.fbx; then NAME.manifest.json, which
records a hash of the inputs (the clip's files' sizes and times, the markers' SHA-256, the
options) and each output's size. A task writes into a hidden staging folder inside ``out_dir``
(.partial-NAME-*), renames each finished file into place (atomic on one file system), and writes
the manifest last: a task killed at any point leaves no half-written output under its final name
and no manifest that vouches for a missing one, so running it again redoes exactly that clip.

Blender outputs (--blend, --fbx, --retarget; --bvh then comes from Blender too, so it matches
the .blend: feet pinned, or the rig's motion) run in a fresh Blender process per clip:
``python scripts/vidmocap_batch.py -- run ...`` when the worker has the ``bpy`` module, or
``BLENDER -b --python scripts/vidmocap_batch.py -- run ...`` for a binary named by ``blender``,
given the clip's tracks (``--tracks``) so that Blender does not track it again.
The core stays free of bpy, and a crash inside Blender fails that clip instead of the worker.
Without Blender outputs, --bvh is written by the core (core.retarget.bvh) from the solve.
"""

import glob
import hashlib
import importlib.util
import json
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time

from ..io.atomic import new_file_mode, write_json
from ..io.digest import sha256_of
from ..errors import VidmocapError

MOVIE_EXTENSIONS = (".mp4", ".mov", ".avi", ".mkv", ".webm", ".m4v", ".mpg", ".mpeg", ".ogv")
PARTIAL_PREFIX = ".partial-"
MANIFEST_VERSION = 1
# the checkout's headless entry point (vidmocap_addon/cli.py behind it), run by Blender or bpy
BATCH_SCRIPT = os.path.join(os.path.abspath(os.path.join(os.path.dirname(__file__), *[os.pardir] * 2)),
                            "scripts", "vidmocap_batch.py")
# options that change what a clip's outputs hold (the manifest's hash covers them)
OUTPUT_OPTIONS = ("blend", "bvh", "fbx", "retarget", "in_place", "foot_contact", "focal_mm",
                  "sensor_mm", "focal_px", "height_m", "detector")


def find_clips(folder):
    """[(name, clip path, markers path)] of the clips in ``folder`` that have markers beside them:
    CASE/clip.* (or CASE/frames/) with CASE/markers.json, or NAME.ext with NAME.markers.json (the
    folder form of ``blender -b -c vidmocap run``). Sorted by name. A folder that is itself one
    case (its own markers.json beside its clip) is that one clip."""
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


def plan_jobs(clips, out_dir, *, blend=False, bvh=False, fbx=False, retarget=None,
              in_place=False, foot_contact=True, focal_mm=None, sensor_mm=None, focal_px=None,
              height_m=1.75, blender=None, detector="on"):
    """One job (a dict of convert_clip's keyword arguments) per (name, clip, markers) of
    ``clips``; the settings are the batch's options, the same for every clip."""
    settings = dict(blend=blend, bvh=bvh, fbx=fbx, retarget=retarget, in_place=in_place,
                    foot_contact=foot_contact, focal_mm=focal_mm, sensor_mm=sensor_mm,
                    focal_px=focal_px, height_m=height_m, blender=blender, detector=detector)
    return [dict(name=name, clip=clip, markers=markers, out_dir=str(out_dir), **settings)
            for name, clip, markers in clips]


def needs_blender(job):
    return bool(job["blend"] or job["fbx"] or job["retarget"])


def output_names(job):
    """File names (in out_dir) the job writes, the manifest not included."""
    name = job["name"]
    names = [f"{name}.tracks.json", f"{name}.skeleton.json"]
    for option, ending in (("bvh", ".bvh"), ("blend", ".blend"), ("fbx", ".fbx")):
        if job[option]:
            names.append(name + ending)
    return names


def manifest_path(job):
    return os.path.join(job["out_dir"], f"{job['name']}.manifest.json")


def manifest_frames(job):
    """Frames tracked, from the job's manifest (None without one)."""
    try:
        with open(manifest_path(job), encoding="utf-8") as f:
            return int(json.load(f)["frames"])
    except (OSError, ValueError, KeyError, TypeError):
        return None


def _file_stats(path):
    """[[name, size in bytes, mtime in ns]] of a file, or of every file in a folder."""
    if os.path.isdir(path):
        files = sorted(glob.glob(os.path.join(path, "*")))
    else:
        files = [path]
    out = []
    for f in files:
        st = os.stat(f)
        out.append([os.path.basename(f), st.st_size, st.st_mtime_ns])
    return out


def rig_file(spec):
    """FILE.blend of a ``FILE.blend:ARMATURE`` spec (split after the last ".blend:", as the
    headless command does); raises VidmocapError."""
    at = spec.lower().rfind(".blend:")
    if at < 0 or not spec[at + len(".blend:"):]:
        raise VidmocapError(f"--retarget {spec!r}: give FILE.blend:ARMATURE")
    return spec[:at + len(".blend")]


def input_state(job):
    """(hash of the inputs, newest input mtime in ns). The clip is identified by its files'
    sizes and modification times (hashing every frame of a long take on each rerun would cost
    as much as decoding it), the markers by their SHA-256, the rig file like the clip."""
    clip = _file_stats(job["clip"])
    rig = _file_stats(rig_file(job["retarget"])) if job["retarget"] else []
    options = {k: job[k] for k in OUTPUT_OPTIONS}
    document = {"version": MANIFEST_VERSION, "clip": clip, "rig": rig, "options": options,
                "markers": sha256_of(job["markers"])}
    key = hashlib.sha256(json.dumps(document, sort_keys=True).encode("utf-8")).hexdigest()
    newest = max([s[2] for s in clip + rig] + [os.stat(job["markers"]).st_mtime_ns])
    return key, newest


def up_to_date(job):
    """True when the job's manifest matches its inputs now and every output it lists is there,
    of the size recorded and newer than every input."""
    try:
        with open(manifest_path(job), encoding="utf-8") as f:
            manifest = json.load(f)
        key, newest = input_state(job)
        if manifest.get("inputs") != key:
            return False
        sizes = manifest["outputs"]
        for name in output_names(job):
            st = os.stat(os.path.join(job["out_dir"], name))
            if st.st_size != sizes[name] or st.st_mtime_ns < newest:
                return False
    except (OSError, ValueError, KeyError, TypeError):
        return False
    return True


def remove_partials(out_dir, names=None):
    """Remove staging folders (.partial-NAME-*) left by tasks that were killed; only those of
    ``names`` when given. Returns how many were removed."""
    removed = 0
    for path in glob.glob(os.path.join(glob.escape(str(out_dir)), PARTIAL_PREFIX + "*")):
        rest = os.path.basename(path)[len(PARTIAL_PREFIX):]
        if names is not None and rest.rpartition("-")[0] not in names:
            continue
        shutil.rmtree(path, ignore_errors=True)
        removed += 1
    return removed


def worker_name():
    return f"{socket.gethostname()}:{os.getpid()}"


def failed_result(name, reason, seconds=None, worker=None):
    """The result of a clip that failed: ``reason`` is its one line."""
    return {"clip": name, "status": "failed", "frames": None, "seconds": seconds,
            "reason": reason, "worker": worker, "files": []}


def blender_command(blender):
    """The command that runs the headless ``run`` on this worker: [program, ..., "--"].
    Raises VidmocapError (the clip's one-line reason) when the worker has neither a working
    ``blender`` binary nor the bpy module."""
    host = socket.gethostname()
    if not os.path.isfile(BATCH_SCRIPT):
        raise VidmocapError(f"the Blender outputs need {BATCH_SCRIPT} on worker {host} (run the "
                            "workers from a checkout)")
    if blender:
        program = shutil.which(blender)
        if program is None:
            raise VidmocapError(f"--blender {blender}: no such program on worker {host}")
        return [program, "-b", "--python-exit-code", "1", "--python", BATCH_SCRIPT, "--"]
    if importlib.util.find_spec("bpy") is None:
        raise VidmocapError(f"the Blender outputs (--blend, --fbx, --retarget) need the bpy "
                            f"module or --blender BINARY, and worker {host} has neither")
    return [sys.executable, BATCH_SCRIPT, "--"]


def _blender_reason(proc):
    """The one-line reason of a failed headless run: its FAILED line, else its last line."""
    lines = [line.strip() for line in (proc.stdout + "\n" + proc.stderr).splitlines()
             if line.strip()]
    for line in lines:
        if line.startswith("FAILED"):
            return "Blender: " + line.split(")", 1)[-1].strip()
    said = [line for line in lines if line.startswith("vidmocap:")]
    if proc.returncode == 2 and said:  # a usage error: the command's one line
        return "Blender: " + said[-1][len("vidmocap:"):].strip()
    return f"Blender exited with code {proc.returncode}" + (f": {lines[-1]}" if lines else "")


def _blender_outputs(command, job, stage):
    """Run the headless conversion of the job's clip into ``stage`` (NAME.blend, and NAME.bvh /
    NAME.fbx when asked), from the tracks already in ``stage`` (the clip is not tracked twice;
    Blender solves again, with its foot-contact clean-up). Raises VidmocapError with Blender's
    one-line reason."""
    name = job["name"]
    argv = ["run", job["clip"], "--markers", job["markers"],
            "--tracks", os.path.join(stage, f"{name}.tracks.json"),
            "--out", os.path.join(stage, f"{name}.blend")]
    for option, ending in (("bvh", ".bvh"), ("fbx", ".fbx")):
        if job[option]:
            argv += [f"--{option}", os.path.join(stage, name + ending)]
    if job["retarget"]:
        argv += ["--retarget", job["retarget"]] + (["--in-place"] if job["in_place"] else [])
    if not job["foot_contact"]:
        argv.append("--no-foot-contact")
    for option, key in (("--focal-mm", "focal_mm"), ("--sensor-mm", "sensor_mm"),
                        ("--focal-px", "focal_px"), ("--height", "height_m")):
        if job[key] is not None:
            argv += [option, repr(float(job[key]))]
    proc = subprocess.run(command + argv, capture_output=True, text=True, errors="replace",
                          stdin=subprocess.DEVNULL)
    if proc.returncode != 0 or not os.path.isfile(argv[argv.index("--out") + 1]):
        raise VidmocapError(_blender_reason(proc))


def _track_and_solve(job):
    """(core Tracks, core Skeleton3D) of the job's clip: core.tracks.tracker then core.skeleton.reconstruct,
    the options checked before the work."""
    from ..skeleton.camera import CameraSpec
    from ..io.formats import check_marker_image_size, read_markers
    from ..skeleton.solve import check_tracks, solve
    from ..tracks.tracker import track_clip
    from ..io.video import open_video

    if job["focal_px"] is not None and (job["focal_mm"] is not None
                                        or job["sensor_mm"] is not None):
        raise VidmocapError("give the focal length either in mm or in pixels, not both")
    camera = CameraSpec(focal_px=job["focal_px"], focal_mm=job["focal_mm"],
                        sensor_width_mm=job["sensor_mm"])
    source = open_video(job["clip"])
    markers = read_markers(job["markers"])
    check_marker_image_size(markers, source.size, job["markers"])
    camera.focal_in_pixels(source.size)  # a bad camera fails before the long work
    tracks = track_clip(source, markers, detector=job["detector"])
    check_tracks(tracks)
    skeleton = solve(tracks, camera=camera, height_m=job["height_m"])
    return tracks, skeleton


def convert_clip(*, name, clip, markers, out_dir, blend=False, bvh=False, fbx=False,
                 retarget=None, in_place=False, foot_contact=True, focal_mm=None, sensor_mm=None,
                 focal_px=None, height_m=1.75, blender=None, detector="on"):
    """Convert one clip: track its 16 joints from the frame-one ``markers``, solve in 3D, and
    write the outputs the options ask for into ``out_dir`` (see the module docstring).

    name: the clip's name (its outputs' stem); clip: movie file or image folder; markers:
    markers.json path; blend / bvh / fbx: write NAME.blend / .bvh / .fbx; retarget:
    "FILE.blend:ARMATURE" to bake the motion onto (Blender); in_place: drop the rig's root
    travel; foot_contact: pin planted feet (Blender outputs); focal_mm + sensor_mm or focal_px:
    the camera (estimated when none); height_m: the subject's height, m; blender: a Blender
    binary for the Blender outputs (else the bpy module); detector: "on" (the fused tracker),
    "fast" (the same, the model on every other frame) or "off" (the paper's tracker alone), as
    ``track --detector``.

    Returns {"clip": name, "status": "converted" | "failed", "frames": tracked frames or None,
    "seconds": wall time, "reason": one line or None, "worker": "host:pid", "files": [names]},
    and when converted "started" / "ended": the task's UNIX times, s.
    A clip's own problem (bad markers, unreadable video, a worker without Blender) is a
    "failed" result, not an exception: retrying it elsewhere would fail the same way. Any other
    exception propagates, for the engine to retry.
    """
    job = dict(name=name, clip=clip, markers=markers, out_dir=str(out_dir), blend=blend, bvh=bvh,
               fbx=fbx, retarget=retarget, in_place=in_place, foot_contact=foot_contact,
               focal_mm=focal_mm, sensor_mm=sensor_mm, focal_px=focal_px, height_m=height_m,
               blender=blender, detector=detector)
    start = time.monotonic()
    started = time.time()
    stage = None
    try:
        command = blender_command(blender) if needs_blender(job) else None
        for path, what in ((clip, "clip"), (markers, "markers file")):
            if not os.path.exists(path):
                raise VidmocapError(f"{path}: no such {what}")
        key, _newest = input_state(job)
        os.makedirs(job["out_dir"], exist_ok=True)
        stage = tempfile.mkdtemp(prefix=f"{PARTIAL_PREFIX}{name}-", dir=job["out_dir"])
        tracks, skeleton = _track_and_solve(job)
        from ..io.formats import write_skeleton, write_tracks
        write_tracks(os.path.join(stage, f"{name}.tracks.json"), tracks)
        write_skeleton(os.path.join(stage, f"{name}.skeleton.json"), skeleton)
        if command is not None:
            _blender_outputs(command, job, stage)
        elif bvh:
            from ..retarget.bvh import write_bvh
            write_bvh(os.path.join(stage, f"{name}.bvh"), skeleton, fps=tracks.fps)
        files = output_names(job)
        sizes = {f: os.path.getsize(os.path.join(stage, f)) for f in files}
        # the old manifest goes first: until the new one is written, the clip counts as not done
        if os.path.exists(manifest_path(job)):
            os.unlink(manifest_path(job))
        mode = new_file_mode()
        for f in files:
            # Blender's own files too get the umask's mode: readable by whoever reads the folder
            os.chmod(os.path.join(stage, f), mode)
            os.replace(os.path.join(stage, f), os.path.join(job["out_dir"], f))
        write_json(manifest_path(job), {"inputs": key, "outputs": sizes,
                                        "frames": int(len(tracks.frames))}, indent=1)
    except VidmocapError as err:
        return failed_result(name, str(err), round(time.monotonic() - start, 3), worker_name())
    except OSError as err:  # unreadable input or an unwritable out_dir: the clip's own problem
        return failed_result(name, f"{err.filename or out_dir}: {err.strerror}",
                             round(time.monotonic() - start, 3), worker_name())
    finally:
        if stage is not None:
            shutil.rmtree(stage, ignore_errors=True)
    return {"clip": name, "status": "converted", "frames": int(len(tracks.frames)),
            "seconds": round(time.monotonic() - start, 3), "reason": None,
            "worker": worker_name(), "files": files, "started": round(started, 3),
            "ended": round(time.time(), 3)}
