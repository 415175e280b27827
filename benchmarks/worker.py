"""One benchmark measurement in its own process, pinned to one CPU (run.py starts it).

    python -m benchmarks.worker track CASE_DIR METHOD TRACKS_OUT RESULT_OUT --cpu N [--venv DIR]
    python -m benchmarks.worker memory CLIP MARKERS FRAMES RESULT_OUT --cpu N
        [--detector on|fast|off]

``track`` runs METHOD (vidmocap = our tracker with the landmark model, vidmocap-fast = the same
with the model on every other frame, vidmocap-off = the paper's tracker alone, model-alone,
mediapipe (in the venv DIR), lk, blender-default, blender-tuned) on a case from its frame-one
markers, writes the tracks and a JSON result {"frames_tracked", "fps", ...}.
``memory`` runs our tracker streaming the first FRAMES frames of CLIP with the real reader and
reports the process's peak resident memory growth during tracking (Linux VmHWM, reset through
/proc/self/clear_refs just before tracking) and the tracemalloc peak (Python and numpy memory).
The process pins itself to one CPU and caps every thread pool at 1 before numpy is imported.
"""

import json
import os
import sys
import time

THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
                    "NUMEXPR_NUM_THREADS", "VECLIB_MAXIMUM_THREADS")


def _one_core(cpu):
    os.sched_setaffinity(0, {cpu})
    for name in THREAD_VARIABLES:
        os.environ[name] = "1"
    import cv2
    cv2.setNumThreads(1)


def _status_kib(field):
    with open("/proc/self/status", encoding="ascii") as f:
        for line in f:
            if line.startswith(field + ":"):
                return int(line.split()[1])
    raise RuntimeError(f"/proc/self/status has no {field}")


def detector_tracker(detector):
    """core.tracks.tracker.track_clip with ``detector`` ("on" / "fast" / "off") bound;
    VidmocapError where this branch's tracker has no detector (the paper's tracker alone is then
    what "off" means)."""
    import functools
    import inspect

    from core.errors import VidmocapError
    from core.tracks.tracker import track_clip
    if "detector" in inspect.signature(track_clip).parameters:
        return functools.partial(track_clip, detector=detector)
    if detector == "off":
        return track_clip
    raise VidmocapError("core.tracks.tracker.track_clip has no detector on this branch: only the "
                        "paper's tracker (detector off) can run")


def run_track(case_dir, method, tracks_out, venv=None):
    from benchmarks.cases import load_case
    from benchmarks.sources import DecodedClip
    from core.io.formats import write_tracks

    case = load_case(case_dir)
    result = {"method": method, "case": case.name}
    from benchmarks.page import DETECTOR
    if method in DETECTOR or method in ("model-alone", "lk"):
        if method in DETECTOR:
            tracker = detector_tracker(DETECTOR[method])
        elif method == "model-alone":
            from benchmarks.anchors_model import track_model_alone as tracker
        else:
            from benchmarks.anchors_lk import track_lk as tracker
        source = DecodedClip(case.clip_path)
        start, start_cpu = time.perf_counter(), time.process_time()
        tracks = tracker(source, case.markers)
        timings = {"wall_seconds": time.perf_counter() - start,
                   "cpu_seconds": time.process_time() - start_cpu,
                   "decode_seconds": source.decode_seconds}
    elif method in ("blender-default", "blender-tuned"):
        from benchmarks.anchors_blender import track_blender
        tracks, timings = track_blender(case.clip_path, case.markers, method.split("-")[1])
    elif method == "mediapipe":
        from benchmarks.anchors_mediapipe import track_mediapipe
        tracks, timings = track_mediapipe(case.clip_path, case.fps, os.sched_getaffinity(0).pop(),
                                          venv)
    else:
        raise SystemExit(f"unknown method {method!r}")
    result.update(timings)
    if method == "mediapipe":
        from benchmarks.anchors_mediapipe import tracks_document
        from core.io.formats import write_json
        write_json(tracks_out, tracks_document(tracks))
    else:
        write_tracks(tracks_out, tracks)
    # frames tracked: every frame after the marked one; fps = frames / seconds
    frames_tracked = len(tracks.frames) - 1
    result.update(frames_tracked=frames_tracked,
                  fps=frames_tracked / timings["wall_seconds"],
                  fps_cpu=frames_tracked / timings["cpu_seconds"])
    return result


def run_memory(clip, markers_path, frame_count, detector="on"):
    import resource
    import tracemalloc

    from core.io.formats import read_markers
    from core.io.video import open_video

    track_clip = detector_tracker(detector)
    source = open_video(clip)
    markers = read_markers(markers_path)
    rss_before = _status_kib("VmRSS")
    with open("/proc/self/clear_refs", "w", encoding="ascii") as f:
        f.write("5")  # reset VmHWM (the peak) to the current RSS
    tracemalloc.start()
    tracks = track_clip(source, markers, last=frame_count)
    _current, traced_peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return {"frames": int(len(tracks.frames)), "rss_before_kib": rss_before,
            "peak_rss_kib": _status_kib("VmHWM"),
            "ru_maxrss_kib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss,
            "tracemalloc_peak_kib": traced_peak / 1024}


def _option(argv, name, default=None):
    """(value of ``name`` in argv or default, argv without the option and its value)."""
    if name not in argv:
        return default, argv
    i = argv.index(name)
    return argv[i + 1], argv[:i] + argv[i + 2:]


def main(argv):
    cpu, args = _option(argv, "--cpu")
    venv, args = _option(args, "--venv")
    detector, args = _option(args, "--detector", "on")
    cpu = int(cpu)
    _one_core(cpu)
    if args[0] == "track":
        result = run_track(args[1], args[2], args[3], venv)
        out = args[4]
    elif args[0] == "memory":
        result = run_memory(args[1], args[2], int(args[3]), detector)
        out = args[4]
    else:
        raise SystemExit(__doc__)
    result["cpu"] = cpu
    with open(out, "w", encoding="utf-8") as f:
        json.dump(result, f)


if __name__ == "__main__":
    main(sys.argv[1:])
