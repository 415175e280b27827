"""The tracker's benchmark: our tracker against the anchors a user would pick instead.

    python benchmarks/run.py [--clips ../shared/bench/clips] [--extra DIR] [--no-made-cases]
                             [--out docs/benchmark.md] [--methods vidmocap,vidmocap-off,...]
                             [--skip-3d] [--only NAME,...] [--work DIR] [--cpu N]
                             [--mediapipe-venv DIR] [--memory-clip NAME] [--skip-speed]
                             [--bvh ../shared/bench/bvh] [--skip-retarget]

Methods: vidmocap (our tracker, the landmark model fused with the paper's tracker), vidmocap-fast
(the same with the model on every other frame, ``detector="fast"``), vidmocap-off (the paper's
tracker alone, ``detector="off"``), model-alone (benchmarks/anchors_model.py: the
landmark model on our crop, no fusion), mediapipe (MediaPipe Pose 0.10.21 in a venv of its own,
benchmarks/anchors_mediapipe.py, made once in --mediapipe-venv, default WORK/venv-mediapipe), lk,
blender-default, blender-tuned. Default: all of them.

Cases: every case folder of --clips, of each --extra folder, and the project-made cases
(benchmarks/made_cases.py: a clip with two people, the marked one not the largest), written once
into WORK/made-cases (never into the repository; --no-made-cases leaves them out).

For every case it runs each method from the same frame-one markers in its own process pinned to one
CPU (benchmarks/worker.py), writes the tracks to WORK/CASE/METHOD.tracks.json, scores them with
core.sample.metrics on the case's scored joints (16) and on the 14 MediaPipe maps (no head_top, no chest;
``SHARED_JOINTS``), checks both against the reference ../shared/bench/score.py (the 14 through a
copy of gt.json in WORK/CASE/joints14/ whose ``scored_joints`` lists them), and stops with an error
if they disagree beyond score.py's rounding. Speed: `python -m core track` as a whole process (and
MediaPipe's whole pipeline, streaming the clip) pinned to one CPU, on every 960x540 case (unless
--skip-speed). It also writes WORK/CASE/gt.tracks.json (tracks made from gt.json) for the 3D rows
"from ground-truth 2D", runs benchmarks/reconstruction.py's run_3d when that module exists
(unless --skip-3d), runs benchmarks/retarget.py's run_retarget on the clips it has a BVH source
for (walk, run-side; unless --skip-retarget), measures our tracker's memory against clip length,
writes every row to WORK/results.json and the page --out (generated; never edit it by hand).

The 3D hook: ``benchmarks.reconstruction.run_3d(case_dir, tracks_path, gt_tracks_path, out_dir)``
returns a list of row dicts {"variant", "source" ("gt-2d" or "tracked"), "mpjpe_mm",
"pa_mpjpe_mm", "abs_mpjpe_mm", "accel_mm", "bone_spread_mm", ...}; a row that names the
skeleton.json it scored under "skeleton" is re-scored here with core.sample.metrics and score.py, and
the run stops if they disagree with the row. Extra numeric keys become extra columns. The
"tracked" rows use our tracker's tracks (vidmocap, else vidmocap-off).
"""

import argparse
import datetime
import importlib.util
import json
import os
import platform
import shlex
import subprocess
import sys
import tempfile
import time

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if REPO not in sys.path:
    sys.path.insert(0, REPO)

from benchmarks import page  # noqa: E402
from benchmarks.cases import find_cases, load_case, prediction_xy, tracks_from_ground_truth  # noqa: E402
from benchmarks.sources import write_ping_pong_clip  # noqa: E402
from core.errors import VidmocapError  # noqa: E402
from core.io.formats import read_skeleton, read_tracks, write_json, write_tracks  # noqa: E402
from core.sample.metrics import normalised_errors, score_2d, score_3d  # noqa: E402
from core.body import JOINT_INDEX, JOINTS  # noqa: E402
from benchmarks.anchors_mediapipe import SHARED_JOINTS  # noqa: E402

METHODS = ("vidmocap", "vidmocap-fast", "vidmocap-off", "model-alone", "mediapipe", "lk",
           "blender-default", "blender-tuned")
OURS = page.OURS
SCORE_PY = os.path.join(os.path.dirname(REPO), "shared", "bench", "score.py")
MEMORY_FRAMES = (120, 240, 480)


class Disagreement(Exception):
    """core.sample.metrics and score.py give different numbers for the same files."""


def run_score_py(score_py, case_dir, tracks_path, skeleton_path=None):
    """score.py's metrics (a dict) for a tracks file (and a skeleton file)."""
    command = [sys.executable, score_py, case_dir, tracks_path]
    if skeleton_path:
        command.append(skeleton_path)
    done = subprocess.run(command, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise Disagreement(f"score.py failed on {tracks_path}: {done.stderr.strip() or done.stdout}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def _decimals(key):
    """The decimals score.py rounds each metric to."""
    if key == "torso_px" or key.endswith("mpjpe_mm"):
        return 1
    if key == "accel_mm":
        return 2
    return 4


def check_agreement(ours, reference, what):
    """Raise Disagreement unless every score.py metric equals ours up to score.py's rounding."""
    missing = sorted(set(reference) - set(ours))
    if missing:
        raise Disagreement(f"{what}: core.sample.metrics lacks {missing} that score.py reports")
    for key, value in reference.items():
        # |ours - score.py| <= half a unit of score.py's last decimal (plus float slack)
        tolerance = 0.5 * 10 ** -_decimals(key) + 1e-9
        if abs(ours[key] - value) > tolerance:
            raise Disagreement(f"{what}: {key} is {ours[key]:.6f} by core.sample.metrics, {value} by score.py")


def run_worker(args, cpu):
    """Run benchmarks/worker.py in a fresh process; returns its JSON result."""
    with tempfile.NamedTemporaryFile(suffix=".json", delete=False) as f:
        result_path = f.name
    env = dict(os.environ, PYTHONPATH=REPO + os.pathsep + os.environ.get("PYTHONPATH", ""))
    command = [sys.executable, "-m", "benchmarks.worker", *args, result_path, "--cpu", str(cpu)]
    done = subprocess.run(command, cwd=REPO, env=env, capture_output=True, text=True, check=False)
    try:
        if done.returncode != 0:
            tail = "\n".join(done.stderr.strip().splitlines()[-5:])
            raise VidmocapError(f"worker {' '.join(args)} failed (exit {done.returncode}):\n{tail}")
        with open(result_path, encoding="utf-8") as f:
            return json.load(f)
    finally:
        os.unlink(result_path)


def shared_scored(case):
    """The case's scored joint indices among SHARED_JOINTS (the 14 MediaPipe maps)."""
    return [j for j in case.scored if JOINTS[j] in SHARED_JOINTS]


def subset_case_dir(case, work, joints):
    """A folder WORK/CASE/joints14 holding a copy of the case's gt.json whose ``scored_joints``
    lists ``joints`` (indices), so score.py scores that subset the way core.sample.metrics does."""
    folder = os.path.join(work, case.name, f"joints{len(joints)}")
    path = os.path.join(folder, "gt.json")
    if not os.path.exists(path):
        os.makedirs(folder, exist_ok=True)
        with open(os.path.join(case.folder, "gt.json"), encoding="utf-8") as f:
            gt = json.load(f)
        gt["scored_joints"] = [JOINTS[j] for j in joints]
        with open(path, "w", encoding="utf-8") as f:
            json.dump(gt, f)
    return folder


def failed_tracks_document(case):
    """tracks.json of a method that failed on a case: the markers on frame 1, null after it."""
    joints = {}
    for j, name in enumerate(JOINTS):
        xy = [None] * len(case.frames)
        xy[0] = [float(v) for v in case.markers.xy[j]]
        joints[name] = {"xy": xy, "confidence": [0.0] * len(case.frames)}
    return {"image_size": list(case.image_size), "fps": case.fps,
            "frames": [int(f) for f in case.frames], "joints": joints}


def score_method(case, method, work, cpu, score_py, venv=None):
    """Track one case with one method; returns a row dict (metrics on the case's scored joints,
    "j14": the metrics on the 14 shared joints, fps, timings, paths)."""
    tracks_path = os.path.join(work, case.name, f"{method}.tracks.json")
    extra = ["--venv", venv] if method == "mediapipe" else []
    try:
        result = run_worker(["track", case.folder, method, tracks_path, *extra], cpu)
    except VidmocapError as err:
        # a method that crashes gives the user nothing: every joint after frame 1 is lost
        failure = " ".join(str(err).split())[:300]
        print(f"benchmark: {case.name}: {method} FAILED: {failure}", file=sys.stderr, flush=True)
        write_json(tracks_path, failed_tracks_document(case))
        result = {"failed": failure}
    tracks = read_tracks(tracks_path)
    pred = prediction_xy(tracks, case)
    ours = score_2d(pred, case.true_xy, case.visible, case.scored)
    shared = shared_scored(case)
    ours14 = score_2d(pred, case.true_xy, case.visible, shared)
    if score_py:
        check_agreement(ours, run_score_py(score_py, case.folder, tracks_path),
                        f"{case.name}/{method}")
        check_agreement(ours14, run_score_py(score_py, subset_case_dir(case, work, shared),
                                             tracks_path), f"{case.name}/{method} (14 joints)")
    return dict(ours, case=case.name, method=method, tracks=tracks_path, j14=ours14, **{
        k: result[k] for k in ("fps", "fps_cpu", "wall_seconds", "cpu_seconds", "frames_tracked",
                               "decode_seconds", "cold_seconds", "frames_without_person",
                               "failed")
        if k in result},
        pck20_per_joint=per_joint_pck20(tracks, case))


def per_joint_pck20(tracks, case):
    """{joint name: pck20 of that joint} over the scored joints (frames 2..N)."""
    e = normalised_errors(prediction_xy(tracks, case), case.true_xy, case.scored)
    return {JOINTS[j]: float(np.mean(row <= 0.2)) for j, row in zip(case.scored, e)}


def score_3d_rows(case, rows, score_py):
    """Check the 3D rows' metrics against core.sample.metrics and score.py where a skeleton file is named."""
    for row in rows:
        skeleton_path = row.get("skeleton")
        if not skeleton_path:
            continue
        skeleton = read_skeleton(skeleton_path)
        ours = score_3d(skeleton.xyz[:len(case.frames)], case.true_xyz)
        for key in ("mpjpe_mm", "pa_mpjpe_mm", "abs_mpjpe_mm", "accel_mm"):
            if key in row and abs(row[key] - ours[key]) > 0.05 + 1e-9:
                raise Disagreement(f"{case.name}/3D {row.get('variant')}: run_3d says {key} "
                                   f"{row[key]}, core.sample.metrics {ours[key]:.3f}")
        if score_py:
            reference = run_score_py(score_py, case.folder, row["tracks_path"], skeleton_path)
            check_agreement(dict(ours, **score_2d(
                prediction_xy(read_tracks(row["tracks_path"]), case), case.true_xy, case.visible,
                case.scored)), reference, f"{case.name}/3D {row.get('variant')}")
    return rows


def run_3d(case, tracks_path, gt_tracks_path, work, score_py):
    """benchmarks.reconstruction.run_3d's rows for one case (its own out_dir under work)."""
    from benchmarks import reconstruction
    out_dir = os.path.join(work, case.name, "3d")
    os.makedirs(out_dir, exist_ok=True)
    rows = reconstruction.run_3d(case.folder, tracks_path, gt_tracks_path, out_dir)
    for row in rows:
        row.setdefault("tracks_path", gt_tracks_path if row.get("source") == "gt-2d" else tracks_path)
    return [dict(row, case=case.name) for row in score_3d_rows(case, rows, score_py)]


def measure_memory(case, work, cpu, detector="on"):
    """Our tracker's peak memory growth on the first N frames of a ping-pong clip, for each N."""
    clip = os.path.join(work, f"{case.name}-ping-pong.mp4")
    write_ping_pong_clip(case.clip_path, clip, max(MEMORY_FRAMES))
    markers = os.path.join(case.folder, "markers.json")
    try:
        return [run_worker(["memory", clip, markers, str(n), "--detector", detector], cpu)
                for n in MEMORY_FRAMES]
    finally:
        os.unlink(clip)


def _pinned(cpu):
    """preexec_fn: the child process on CPU ``cpu`` only."""
    return lambda: os.sched_setaffinity(0, {cpu})


def cli_has_detector():
    """Whether this branch's `python -m core track` takes --detector."""
    done = subprocess.run([sys.executable, "-m", "core", "track", "--help"], cwd=REPO,
                          capture_output=True, text=True, check=False)
    return "--detector" in done.stdout


def whole_process(command, cpu, env):
    """(wall seconds, CPU seconds) of one whole process pinned to ``cpu``; VidmocapError on failure."""
    import resource
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    done = subprocess.run(command, cwd=REPO, env=env, capture_output=True, text=True, check=False,
                          preexec_fn=_pinned(cpu))
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        tail = "\n".join(done.stderr.strip().splitlines()[-3:])
        raise VidmocapError(f"{' '.join(command[:5])} failed (exit {done.returncode}): {tail}")
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def measure_speed(cases, methods, work, cpu, venv):
    """Whole-process speed on every case of TARGET_SIZE: `python -m core track` (detector on and
    off, as ``methods`` has them) and MediaPipe's pipeline streaming the same clip, one after the
    other per case, each pinned to ``cpu`` with OpenCV and every thread pool at one thread.
    Rows {"case", "method", "frames", "wall_seconds", "cpu_seconds", "fps"}: fps = (frames after
    the first) / the process's wall time (start-up, model loading and decoding included)."""
    env = dict(os.environ, OPENCV_FOR_THREADS_NUM="1", OMP_NUM_THREADS="1",
               OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1",
               PYTHONPATH=REPO + os.pathsep + os.environ.get("PYTHONPATH", ""))
    detector_flag = cli_has_detector()
    rows = []
    for case in cases:
        if tuple(case.image_size) != page.TARGET_SIZE:
            continue
        out = os.path.join(work, case.name, "speed.tracks.json")
        markers = os.path.join(case.folder, "markers.json")
        for method in methods:
            if method in OURS:
                detector = page.DETECTOR[method]
                if not detector_flag and detector != "off":
                    continue
                flag = ["--detector", detector] if detector_flag else []
                command = [sys.executable, "-m", "core", "track", case.clip_path, "--markers",
                           markers, "--out", out, *flag]
            elif method == "mediapipe":
                from benchmarks.anchors_mediapipe import SCRIPT, venv_python
                command = [venv_python(venv), SCRIPT, case.clip_path,
                           os.path.join(work, case.name, "speed.mediapipe.json"), "--cpu",
                           str(cpu), "--stream"]
            else:
                continue
            print(f"benchmark: speed: {case.name}: {method}", file=sys.stderr, flush=True)
            frames = len(case.frames)
            try:
                wall, cpu_seconds = whole_process(command, cpu, env)
            except VidmocapError as err:
                print(f"benchmark: speed: {case.name}: {method} FAILED: {err}", file=sys.stderr)
                rows.append({"case": case.name, "method": method, "frames": frames,
                             "fps": None, "failed": " ".join(str(err).split())[:300]})
                continue
            rows.append({"case": case.name, "method": method, "frames": frames,
                         "wall_seconds": wall, "cpu_seconds": cpu_seconds,
                         "fps": (frames - 1) / wall})
    return rows


def run_retargeting(case, bvh_dir, work):
    """benchmarks.retarget.run_retarget's rows for one case (a row {"clip", "error"} if it
    fails), or [] for a clip without a BVH source. Results in WORK/CASE/retarget/."""
    from benchmarks import retarget
    if case.name not in retarget.SOURCES:
        return []
    try:
        return retarget.run_retarget(case.folder, bvh_dir, os.path.join(work, case.name,
                                                                         "retarget"))
    except VidmocapError as err:
        return [{"clip": case.name, "error": str(err)}]


def _true_world_joints(case):
    """(F, 16, 3) gt.json's world joints (Z up), metres; None when it has none."""
    with open(os.path.join(case.folder, "gt.json"), encoding="utf-8") as f:
        joints = json.load(f)["joints"]
    if not all("xyz_world" in joints[name] for name in JOINTS):
        return None
    return np.stack([np.asarray(joints[name]["xyz_world"], dtype=np.float64) for name in JOINTS],
                    axis=1)


def foot_contact_rows(case, rows_3d):
    """Foot contact on our own reconstruction (what Build Skeleton keys): for every 3D row of
    the case that names its skeleton, the feet's sliding and drift on the frames gt.json has
    them planted (benchmarks.retarget.planted_frames), raw and after
    core.retarget.foot_contact.clean_foot_contact, in the skeleton's own world frame."""
    from benchmarks.retarget import planted_frames
    from core.retarget.foot_contact import clean_foot_contact, contact_drift, sliding_speed
    from core.body import JOINT_INDEX
    ankles = [JOINT_INDEX["ankle_l"], JOINT_INDEX["ankle_r"]]
    truth = _true_world_joints(case)
    if truth is None:
        return []
    truth = truth[:, ankles]
    planted = planted_frames(truth, case.fps, float(np.percentile(truth[:, :, 2], 5.0)))
    out = []
    for row in rows_3d:
        if row.get("case") != case.name or not row.get("skeleton") or "error" in row:
            continue
        skeleton = read_skeleton(row["skeleton"])
        world = skeleton.extra.get("world")
        if not world:
            continue
        # X_world = R X_cam + t
        joints = (skeleton.xyz[:len(case.frames)] @ np.asarray(world["R_cam_to_world"]).T
                  + np.asarray(world["t_cam_to_world"]))
        result = {"case": case.name, "variant": row.get("variant"), "source": row.get("source")}
        try:
            cleaned = clean_foot_contact(joints, case.fps)
        except VidmocapError as err:
            out.append(dict(result, error=str(err)))
            continue
        result["detected_share"] = float(cleaned.contact.mean())
        for label, path in (("before", joints[:, ankles]), ("after", cleaned.joints[:, ankles])):
            drift = contact_drift(path, planted)
            if drift.size == 0:  # no foot planted long enough in the truth: nothing to measure
                break
            result[f"slide_{label}_mm_s"] = 1000.0 * sliding_speed(path, planted, case.fps)
            result[f"drift_{label}_mm"] = 1000.0 * float(drift.max())
        else:
            out.append(result)
    return out


def made_cases_names():
    from benchmarks.made_cases import MADE
    return MADE.keys()


def parse_args(argv):
    parser = argparse.ArgumentParser(prog="benchmarks/run.py", description=__doc__.split("\n")[0])
    parser.add_argument("--clips", default=os.path.join(os.path.dirname(REPO), "shared", "bench",
                                                        "clips"))
    parser.add_argument("--out", default=os.path.join(REPO, "docs", "benchmark.md"))
    parser.add_argument("--methods", default=",".join(METHODS))
    parser.add_argument("--skip-3d", action="store_true")
    parser.add_argument("--only", help="comma-separated case names to run (default: every case)")
    parser.add_argument("--work", help="folder for the tracks and results (default: a new one in /tmp)")
    parser.add_argument("--cpu", type=int, default=max(os.sched_getaffinity(0)),
                        help="the CPU every measurement is pinned to (default: the last one)")
    parser.add_argument("--bvh", default=os.path.join(os.path.dirname(REPO), "shared", "bench",
                                                      "bvh"),
                        help="the BVH sources of the clips, for the retargeting rows")
    parser.add_argument("--skip-retarget", action="store_true")
    parser.add_argument("--memory-clip", default="walk",
                        help="the case whose clip the memory runs use (needs our tracker)")
    parser.add_argument("--extra", action="append", default=[],
                        help="another folder of case folders (repeatable)")
    parser.add_argument("--no-made-cases", action="store_true",
                        help="leave out the project-made cases (benchmarks/made_cases.py)")
    parser.add_argument("--mediapipe-venv",
                        help="the venv MediaPipe runs in (default: WORK/venv-mediapipe; made once)")
    parser.add_argument("--skip-speed", action="store_true",
                        help="no whole-process speed rows")
    args = parser.parse_args(argv)
    args.methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    unknown = [m for m in args.methods if m not in METHODS]
    if unknown:
        parser.error(f"unknown method {unknown[0]!r} (methods are: {', '.join(METHODS)})")
    return args


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    args = parse_args(argv)
    work = os.path.abspath(args.work or tempfile.mkdtemp(prefix="vidmocap-bench-"))
    os.makedirs(work, exist_ok=True)
    venv = os.path.abspath(args.mediapipe_venv or os.path.join(work, "venv-mediapipe"))
    score_py = SCORE_PY if os.path.isfile(SCORE_PY) else None
    started = datetime.datetime.now(datetime.timezone.utc)
    load_before = os.getloadavg()
    folders = find_cases(args.clips)
    extra_names = []
    for extra in args.extra:
        found = find_cases(extra)
        folders += found
        extra_names += [os.path.basename(f) for f in found]
    if not args.no_made_cases:
        from benchmarks import made_cases
        folders += made_cases.make_all(os.path.join(work, "made-cases"),
                                       log=lambda m: print(f"benchmark: {m}", file=sys.stderr))
    if args.only:
        wanted = {name.strip() for name in args.only.split(",")}
        folders = [f for f in folders if os.path.basename(f) in wanted]
        if not folders:
            raise VidmocapError(f"{args.clips}: no case named {args.only}")
    cases = [load_case(folder) for folder in folders]
    if "mediapipe" in args.methods:
        from benchmarks.anchors_mediapipe import ensure_venv
        ensure_venv(venv, log=lambda m: print(f"benchmark: {m}", file=sys.stderr, flush=True))
    ours_method = next((m for m in OURS if m in args.methods), None)
    rows, rows_3d, rows_retarget, rows_feet, memory, speed = [], [], [], [], [], []
    retarget_bvh = os.path.isdir(args.bvh) and not args.skip_retarget
    for case in cases:
        os.makedirs(os.path.join(work, case.name), exist_ok=True)
        gt_tracks_path = os.path.join(work, case.name, "gt.tracks.json")
        write_tracks(gt_tracks_path, tracks_from_ground_truth(case))
        for method in args.methods:
            print(f"benchmark: {case.name}: {method}", file=sys.stderr, flush=True)
            rows.append(score_method(case, method, work, args.cpu, score_py, venv))
        has_reconstruction = importlib.util.find_spec("benchmarks.reconstruction") is not None
        if not args.skip_3d and has_reconstruction and case.true_xyz is not None:
            print(f"benchmark: {case.name}: 3D", file=sys.stderr, flush=True)
            tracks_path = (os.path.join(work, case.name, f"{ours_method}.tracks.json")
                           if ours_method else None)
            rows_3d.extend(run_3d(case, tracks_path, gt_tracks_path, work, score_py))
            rows_feet.extend(foot_contact_rows(case, rows_3d))
        if retarget_bvh:
            print(f"benchmark: {case.name}: retargeting", file=sys.stderr, flush=True)
            rows_retarget.extend(run_retargeting(case, args.bvh, work))
    if ours_method:
        memory_case = next((c for c in cases if c.name == args.memory_clip), None)
        if memory_case is not None:
            print(f"benchmark: memory on {memory_case.name}", file=sys.stderr, flush=True)
            try:
                memory = measure_memory(memory_case, work, args.cpu,
                                        page.DETECTOR[ours_method])
            except VidmocapError as err:
                print(f"benchmark: memory FAILED: {err}", file=sys.stderr, flush=True)
    if not args.skip_speed:
        speed = measure_speed(cases, args.methods, work, args.cpu, venv)
    context = {
        "command": "python benchmarks/run.py" + "".join(" " + shlex.quote(a) for a in argv),
        "started": started, "finished": datetime.datetime.now(datetime.timezone.utc),
        "load_before": load_before, "load_after": os.getloadavg(), "cpu": args.cpu,
        "nproc": os.cpu_count(), "cpu_model": page.cpu_model(), "python": platform.python_version(),
        "score_py": score_py, "work": work, "skip_3d": args.skip_3d,
        "has_reconstruction": importlib.util.find_spec("benchmarks.reconstruction") is not None,
        "memory_clip": args.memory_clip, "skip_retarget": args.skip_retarget,
        "bvh_dir": args.bvh if os.path.isdir(args.bvh) else None, "ours": ours_method,
        "skip_speed": args.skip_speed, "mediapipe_version": "0.10.21",
        "clips_dir": args.clips, "extra_cases": extra_names,
        "made_cases": [] if args.no_made_cases else list(made_cases_names()),
    }
    with open(os.path.join(work, "results.json"), "w", encoding="utf-8") as f:
        json.dump({"rows": rows, "speed": speed, "memory": memory,
                   "command": context["command"]}, f, default=str)
    text = page.render(cases, rows, rows_3d, memory, context, rows_retarget=rows_retarget,
                       rows_feet=rows_feet, rows_speed=speed)
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, "w", encoding="utf-8") as f:
        f.write(text)
    print(text)
    print(f"benchmark: wrote {args.out}; tracks in {work}", file=sys.stderr)


if __name__ == "__main__":
    try:
        main()
    except (VidmocapError, Disagreement) as err:
        sys.exit(f"benchmark: error: {err}")
