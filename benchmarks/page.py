"""docs/benchmark.md: the page benchmarks/run.py writes from its measurements (never edited by hand)."""

import statistics

import cv2
import numpy as np

LABELS = {"vidmocap": "vidmocap (ours)", "lk": "OpenCV pyramidal LK",
          "blender-default": "Blender default", "blender-tuned": "Blender tuned"}
ANCHORS = ("lk", "blender-default", "blender-tuned")
TARGET_PCK20 = 0.90
TARGET_MARGIN = 0.10
TARGET_LOST = 0.03
TARGET_FPS = 30.0
TARGET_SIZE = (960, 540)
FLAT_FRAMES = 5  # memory is flat if 4x the frames costs less than this many extra decoded frames
TARGET_3D = {"gt-2d": {"mpjpe_mm": 50.0, "pa_mpjpe_mm": 35.0}, "tracked": {"mpjpe_mm": 90.0}}
COLUMNS_3D = ("mpjpe_mm", "pa_mpjpe_mm", "abs_mpjpe_mm", "accel_mm", "bone_spread_mm")


def cpu_model():
    """The CPU's model name from /proc/cpuinfo ("unknown" where there is none)."""
    try:
        with open("/proc/cpuinfo", encoding="ascii", errors="replace") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "unknown"


def _num(value, digits):
    if value is None:
        return "-"
    return f"{value:.{digits}f}"


def _met(ok):
    return "**met**" if ok else "**not met**"


def _versions():
    import platform
    parts = [f"Python {platform.python_version()}", f"numpy {np.__version__}",
             f"OpenCV {cv2.__version__}"]
    try:
        import bpy
        parts.append(f"bpy {bpy.app.version_string}")
    except ImportError:
        pass
    return ", ".join(parts)


def _table_2d(cases, rows):
    lines = ["| clip | frames, size, torso | method | pck10 | pck20 | lost | mean_err | "
             "pck20 visible / occluded | fps (tracking only): wall / CPU |",
             "|---|---|---|---|---|---|---|---|---|"]
    by_case = {c.name: c for c in cases}
    for row in rows:
        case = by_case[row["case"]]
        size = f"{len(case.frames)}, {case.image_size[0]}x{case.image_size[1]}, {row['torso_px']:.0f} px"
        split = f"{_num(row.get('pck20_visible'), 3)} / {_num(row.get('pck20_occluded'), 3)}"
        name = LABELS[row["method"]]
        if row["method"] == "vidmocap":
            name = f"**{name}**"
        lines.append(f"| {case.name} | {size} | {name} | {row['pck10']:.3f} | {row['pck20']:.3f} | "
                     f"{row['lost']:.3f} | {row['mean_err']:.3f} | {split} | {row['fps']:.1f} / "
                     f"{row['fps_cpu']:.1f} |")
    return lines


def _averages(rows, methods):
    lines = ["| method | pck10 | pck20 | lost | mean_err | fps wall / CPU (mean over clips) |",
             "|---|---|---|---|---|---|"]
    for method in methods:
        mine = [r for r in rows if r["method"] == method]
        mean = {k: statistics.fmean(r[k] for r in mine) for k in ("pck10", "pck20", "lost",
                                                                 "mean_err", "fps", "fps_cpu")}
        lines.append(f"| {LABELS[method]} | {mean['pck10']:.3f} | {mean['pck20']:.3f} | "
                     f"{mean['lost']:.3f} | {mean['mean_err']:.3f} | {mean['fps']:.1f} / "
                     f"{mean['fps_cpu']:.1f} |")
    return lines


def _per_joint(rows):
    ours = [r for r in rows if r["method"] == "vidmocap"]
    if not ours:
        return ["Our tracker was not run."]
    joints = list(dict.fromkeys(j for r in ours for j in r["pck20_per_joint"]))
    lines = ["| clip | " + " | ".join(joints) + " |", "|---|" + "---|" * len(joints)]
    for r in ours:
        lines.append(f"| {r['case']} | " + " | ".join(_num(r["pck20_per_joint"].get(j), 2)
                                                     for j in joints) + " |")
    return lines


def best_anchors(cases, rows):
    """{case name: the anchor row with the highest pck20 on that case} (cases with an anchor row)."""
    best = {}
    for case in cases:
        anchors = [r for r in rows if r["case"] == case.name and r["method"] in ANCHORS]
        if anchors:
            best[case.name] = max(anchors, key=lambda r: r["pck20"])
    return best


def _targets(cases, rows, memory):
    ours = {r["case"]: r for r in rows if r["method"] == "vidmocap"}
    best = best_anchors(cases, rows)
    lines = []
    if best:
        lines += ["| clip | best anchor | its pck20 | ours pck20 | ours - best |", "|---|---|---|---|---|"]
        for name, row in best.items():
            mine = ours.get(name)
            lines.append(f"| {name} | {LABELS[row['method']]} | {row['pck20']:.3f} | "
                         f"{_num(mine['pck20'] if mine else None, 3)} | "
                         f"{_num(mine['pck20'] - row['pck20'] if mine else None, 3)} |")
        ours_mean = statistics.fmean(r["pck20"] for r in ours.values()) if ours else None
        lines.append(f"| **average** | | {statistics.fmean(r['pck20'] for r in best.values()):.3f} | "
                     f"{_num(ours_mean, 3)} | |")
        lines.append("")
    if not ours:
        return lines + ["Our tracker was not run (--methods without vidmocap): no targets judged."]
    pck20 = statistics.fmean(r["pck20"] for r in ours.values())
    lost = statistics.fmean(r["lost"] for r in ours.values())
    worst_lost = max(ours.values(), key=lambda r: r["lost"])
    lines += ["| target | measured | |", "|---|---|---|",
              f"| pck20 >= {TARGET_PCK20:.2f} on average over the clips | {pck20:.3f} | "
              f"{_met(pck20 >= TARGET_PCK20)} |"]
    if best and set(best) <= set(ours):
        best_mean = statistics.fmean(r["pck20"] for r in best.values())
        per_clip = all(ours[n]["pck20"] >= best[n]["pck20"] + TARGET_MARGIN for n in best)
        lines.append(f"| pck20 >= best anchor + {TARGET_MARGIN:.2f} (average of the per-clip best "
                     f"anchors: {best_mean:.3f}) | {pck20:.3f} (margin {pck20 - best_mean:+.3f}; "
                     f"on every clip: {'yes' if per_clip else 'no'}) | "
                     f"{_met(pck20 >= best_mean + TARGET_MARGIN)} |")
    lines.append(f"| lost <= {TARGET_LOST:.2f} (average; worst clip {worst_lost['case']} "
                 f"{worst_lost['lost']:.3f}) | {lost:.3f} | {_met(lost <= TARGET_LOST)} |")
    sized = [c.name for c in cases if tuple(c.image_size) == TARGET_SIZE and c.name in ours]
    if sized:
        slowest = min((ours[n] for n in sized), key=lambda r: r["fps"])
        lines.append(f"| >= {TARGET_FPS:.0f} fps on one core on every {TARGET_SIZE[0]}x"
                     f"{TARGET_SIZE[1]} clip (slowest: {slowest['case']}) | {slowest['fps']:.1f} | "
                     f"{_met(slowest['fps'] >= TARGET_FPS)} |")
    default = {r["case"]: r for r in rows if r["method"] == "blender-default"}
    shared = [n for n in ours if n in default]
    if shared:
        slower = [n for n in shared if ours[n]["fps"] < default[n]["fps"]]
        ratio = min(ours[n]["fps"] / default[n]["fps"] for n in shared)
        lines.append(f"| not slower than Blender default on the same clip | lowest ratio ours / "
                     f"Blender default {ratio:.2f}; slower on: {', '.join(slower) or 'none'} | "
                     f"{_met(not slower)} |")
    if memory:
        small, large, extra, limit, flat = memory_flatness(memory)
        lines.append(f"| memory flat in clip length (peak growth {small['frames']} -> "
                     f"{large['frames']} frames < {limit:.1f} MiB) | {extra:+.1f} MiB | {_met(flat)} |")
    return lines


def memory_flatness(memory):
    """(shortest run, longest run, extra peak MiB, limit MiB, flat?) of the memory runs."""
    small, large = memory[0], memory[-1]
    extra = ((large["peak_rss_kib"] - large["rss_before_kib"])
             - (small["peak_rss_kib"] - small["rss_before_kib"])) / 1024
    limit = FLAT_FRAMES * TARGET_SIZE[0] * TARGET_SIZE[1] * 3 / 2 ** 20
    return small, large, extra, limit, extra < limit


def _memory(memory, context):
    if not memory:
        return ["Not measured in this run (it needs the vidmocap method and the clip "
                f"{context['memory_clip']!r})."]
    lines = [f"Our tracker streams the first N frames of a longer clip made from "
             f"{context['memory_clip']} played forwards and backwards (a temporary mp4v movie "
             "read by core.video, the real streaming reader), one process per N, pinned to one "
             "CPU. Peak growth = VmHWM after tracking - VmRSS before it, VmHWM reset through "
             "/proc/self/clear_refs just before tracking; tracemalloc peak = Python and numpy "
             "allocations during tracking (OpenCV's own buffers are not traced).", "",
             "| frames N | peak RSS growth (MiB) | tracemalloc peak (MiB) | process peak RSS with "
             "start-up, ru_maxrss (MiB) |",
             "|---|---|---|---|"]
    for m in memory:
        growth = (m["peak_rss_kib"] - m["rss_before_kib"]) / 1024
        lines.append(f"| {m['frames']} | {growth:.1f} | {m['tracemalloc_peak_kib'] / 1024:.1f} | "
                     f"{m['ru_maxrss_kib'] / 1024:.1f} |")
    small, large, extra, limit, flat = memory_flatness(memory)
    frame_mib = TARGET_SIZE[0] * TARGET_SIZE[1] * 3 / 2 ** 20
    lines += ["", f"From {small['frames']} to {large['frames']} frames the peak grows by {extra:.1f} "
              f"MiB; holding the extra {large['frames'] - small['frames']} decoded frames would take "
              f"{(large['frames'] - small['frames']) * frame_mib:.0f} MiB. Flat (less than "
              f"{FLAT_FRAMES} frames' worth, {limit:.1f} MiB): {_met(flat)}."]
    return lines


def _table_3d(rows_3d, context):
    if context["skip_3d"]:
        return ["Skipped (--skip-3d)."]
    if not context["has_reconstruction"]:
        return ["benchmarks/reconstruction.py does not exist yet: no 3D rows."]
    if not rows_3d:
        return ["No 3D rows (no case with 3D ground truth, or our tracker was not run)."]
    extra = sorted({k for r in rows_3d for k, v in r.items()
                    if isinstance(v, (int, float)) and not isinstance(v, bool)
                    and k not in COLUMNS_3D})
    columns = list(COLUMNS_3D) + extra
    lines = ["| clip | variant | from | " + " | ".join(columns) + " |",
             "|---|---|---|" + "---|" * len(columns)]
    for r in rows_3d:
        if "error" in r:
            lines.append(f"| {r['case']} | {r.get('variant', '-')} | {r.get('source', '-')} | "
                         f"failed: {r['error'].replace('|', '/')} |" + " |" * (len(columns) - 1))
            continue
        # metres (the subject's height) to the millimetre, the rest to a tenth
        lines.append(f"| {r['case']} | {r.get('variant', '-')} | {r.get('source', '-')} | "
                     + " | ".join(_num(r.get(k), 3 if k.endswith("_m") else 1)
                                  for k in columns) + " |")
    lines += ["", "Averages over the clips, with the targets of issue 3 (from ground-truth 2D: "
              "mpjpe <= 50 mm and pa_mpjpe <= 35 mm; end to end: mpjpe <= 90 mm):", "",
              "| variant | from | " + " | ".join(COLUMNS_3D) + " | targets |",
              "|---|---|" + "---|" * len(COLUMNS_3D) + "---|"]
    keys = list(dict.fromkeys((r.get("variant", "-"), r.get("source", "-")) for r in rows_3d))
    for variant, source in keys:
        mine = [r for r in rows_3d if (r.get("variant", "-"), r.get("source", "-")) == (variant, source)
                and "error" not in r]
        failed = sum(1 for r in rows_3d if "error" in r
                     and (r.get("variant", "-"), r.get("source", "-")) == (variant, source))
        if not mine:
            lines.append(f"| {variant} | {source} |" + " - |" * len(COLUMNS_3D)
                         + f" failed on every clip ({failed}) |")
            continue
        mean = {k: statistics.fmean(r[k] for r in mine) for k in COLUMNS_3D
                if all(r.get(k) is not None for r in mine)}
        targets = TARGET_3D.get(source, {})
        verdict = ", ".join(f"{k} {_met(mean[k] <= v)}" for k, v in targets.items() if k in mean)
        if failed:
            note = f"failed on {failed} clip(s), averaged over {len(mine)}"
            verdict = f"{verdict}; {note}" if verdict else note
        lines.append(f"| {variant} | {source} | " + " | ".join(_num(mean.get(k), 1) for k in COLUMNS_3D)
                     + f" | {verdict or '-'} |")
    return lines


def _arrow(row, key, digits=1):
    """"before -> after" of row[key_before] and row[key_after]."""
    return (f"{_num(row.get(key.format('before')), digits)} -> "
            f"{_num(row.get(key.format('after')), digits)}")


def _table_retarget(rows_retarget, context):
    if context.get("skip_retarget"):
        return ["Skipped (--skip-retarget)."]
    if not context.get("bvh_dir"):
        return ["Not run: the clips' BVH sources (--bvh, ../shared/bench/bvh) were not found."]
    if not rows_retarget:
        return ["No rows: none of the clips of this run has a BVH source (walk, run-side)."]
    lines = ["| clip | target | scale | hands mm (pose) | hands max mm | feet mm (pose) | "
             "slide mm/s before -> after | drift mm before -> after | "
             "penetration mm before -> after | gt's own slide mm/s, drift mm | "
             "planted frames: gt / detected (detected outside gt) |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows_retarget:
        if "error" in r:
            lines.append(f"| {r['clip']} | failed: {r['error'].replace('|', '/')} |"
                         + " |" * 9)
            continue
        lines.append(
            f"| {r['clip']} | {r['target']} | {_num(r['scale'], 3)} | "
            f"{_num(r['hand_err_mm'], 1)} ({_num(r['hand_pose_err_mm'], 1)}) | "
            f"{_num(r['hand_err_max_mm'], 1)} | "
            f"{_num(r['foot_err_mm'], 1)} ({_num(r['foot_pose_err_mm'], 1)}) | "
            f"{_arrow(r, 'slide_{}_mm_s')} | {_arrow(r, 'drift_{}_mm')} | "
            f"{_arrow(r, 'penetration_{}_mm')} | {_num(r['gt_slide_mm_s'], 1)}, "
            f"{_num(r['gt_drift_mm'], 1)} | {_num(r['planted_share'], 3)} / "
            f"{_num(r['detected_share'], 3)} ({_num(r['detected_outside_planted'], 3)}) |")
    return lines


def _table_feet(rows_feet):
    if not rows_feet:
        return ["No rows (no 3D row of this run names its skeleton)."]
    lines = ["| clip | variant | from | slide mm/s before -> after | drift mm before -> after | "
             "contact frames detected |", "|---|---|---|---|---|---|"]
    for r in rows_feet:
        if "error" in r:
            lines.append(f"| {r['case']} | {r.get('variant') or '-'} | {r.get('source') or '-'} "
                         f"| failed: {r['error'].replace('|', '/')} | | |")
            continue
        lines.append(f"| {r['case']} | {r.get('variant') or '-'} | {r.get('source') or '-'} | "
                     f"{_arrow(r, 'slide_{}_mm_s')} | {_arrow(r, 'drift_{}_mm')} | "
                     f"{_num(r['detected_share'], 3)} |")
    return lines


def render(cases, rows, rows_3d, memory, context, *, rows_retarget=(), rows_feet=()):
    """The whole page as Markdown text (rows_retarget: benchmarks.retarget.run_retarget's;
    rows_feet: run.foot_contact_rows')."""
    methods = list(dict.fromkeys(r["method"] for r in rows))
    checked = "checked against ../shared/bench/score.py on every file of this run: all agree " \
        "within score.py's rounding" if context["score_py"] else \
        "NOT checked against score.py (../shared/bench/score.py was not found)"
    lines = [
        "# Benchmark: 2D joint tracking (and 3D reconstruction)", "",
        "Generated by `benchmarks/run.py`; do not edit by hand, re-run it.", "",
        f"- Command: `{context['command']}`",
        f"- Date: {context['started']:%Y-%m-%d %H:%M} UTC to {context['finished']:%H:%M} UTC",
        f"- Machine: {context['nproc']} CPUs ({context['cpu_model']}); every measurement pinned to "
        f"CPU {context['cpu']}; load average {context['load_before'][0]:.2f} at the start, "
        f"{context['load_after'][0]:.2f} at the end (frames per second are only comparable on a "
        "quiet machine)",
        f"- Software: {_versions()}",
        f"- Scores: core.metrics, {checked}.", "",
        "## How it is measured", "",
        "Every method starts from the same frame-one markers (markers.json, 16 joints) and tracks "
        "to the clip's last frame. Metrics as in ../shared/bench/README.md, over frames 2..N and "
        "the joints gt.json scores: torso = median true neck-to-pelvis length; pck10 / pck20 = "
        "share of joint-frames within 0.1 / 0.2 torso; lost = share more than 0.5 torso off; "
        "mean_err = mean error / torso, each capped at 2.", "",
        "- **vidmocap (ours)**: `core.tracker.track_clip` with its default options.",
        "- **OpenCV pyramidal LK**: `cv2.calcOpticalFlowPyrLK`, 21x21 window, 3 levels, 30 "
        "iterations / 0.01 px, forward-backward check (round trip within 1 px, as OpenCV's "
        "lk_track.py sample); a failed point keeps its last position with confidence 0.",
        "- **Blender default / tuned**: Blender's own tracker through the bpy module "
        "(`bpy.ops.clip.track_markers` in a clip editor made in the background session), one "
        "track per joint; default = pattern 21, search 71, Location, Keyframe match, prepass; "
        "tuned = pattern 31, search 121, LocRotScale, Previous-frame match, prepass, "
        "normalisation. A track Blender stops (marker disabled or missing) keeps its last "
        "position with confidence 0.",
        "- **Frames per second** = (frames after the first) / time of tracking: wall time (what "
        "the targets are judged on) and the process's CPU time (all threads; less disturbed by "
        "other work on a shared machine). One process per clip and method pinned to one CPU "
        "(os.sched_setaffinity), OpenCV at 1 thread, OMP/OpenBLAS/MKL at 1 thread. "
        "Decoding is excluded: ours and LK get the frames from a "
        "clip decoded into memory beforehand; Blender tracks each clip twice and the second "
        "run is timed, when the frames already sit in Blender's movie cache (both runs must "
        "give the same tracks). The anchors' clocks run over the whole clip even after their "
        "points are lost, and a lost point costs them nothing: a point tracker that gives up "
        "early looks faster.", "",
        "## 2D tracking, per clip and method", ""]
    lines += _table_2d(cases, rows)
    lines += ["", "## Averages over the clips", ""]
    lines += _averages(rows, methods)
    lines += ["", "## Our tracker's pck20 per joint (scored joints only)", ""]
    lines += _per_joint(rows)
    lines += ["", "## Targets (issue 2)", ""]
    lines += _targets(cases, rows, memory)
    lines += ["", "## Memory against clip length", ""]
    lines += _memory(memory, context)
    lines += ["", "## 3D reconstruction (issue 3; `benchmarks/reconstruction.py`)", "",
              "Rows \"gt-2d\" reconstruct from tracks made from gt.json (the reconstruction "
              "alone); rows \"tracked\" from our tracker's tracks of the same run. "
              "bone_spread_mm = mean over the 15 bones of the standard deviation over frames of "
              "the bone's length. The solves run in run.py's own process (not pinned to one CPU); "
              "extra columns are what run_3d reports beside the metrics. The subject's height "
              "(the solver's height_m, a user input: an animator types the actor's height) is the "
              "actor's stature measured from gt.json: the median over frames of the head top's "
              "height above the lower ankle (world Z), divided by 0.961 (the ankle joint sits "
              "0.039 of the height above the floor in core.skeleton's proportions); column "
              "height_m. The row \"full, default height 1.75 m\" solves at the solver's default "
              "height instead: what a wrong height costs.", "",
              "Per clip over every render, with the landmark model's depth cue, the focal "
              "length estimated against the true one, and BlazePose's own 3D alone: "
              "[benchmark-3d.md](benchmark-3d.md) (`python benchmarks/reconstruction_clips.py "
              "--work DIR`).", ""]
    lines += _table_3d(rows_3d, context)
    lines += ["", "## Retargeting and foot contact (issue 5; `benchmarks/retarget.py`)", "",
              "The clip's ground-truth joints (gt.json, world, Z up) retargeted with "
              "core.retarget onto the character of the clip's source BVH (../shared/bench/bvh: "
              "its bones and lengths, stood in a T-pose), and onto the same character with 10 % "
              "longer legs. Hands and feet mm: mean distance of the retargeted wrists and "
              "ankles from gt.json's, \"pose\" with both taken relative to their hip centre; "
              "with longer legs the absolute errors are the other character's size. Planted "
              "frames: a gt ankle slower than 0.1 m/s and within 2 cm of its planted height. "
              "Slide: mean horizontal ankle speed between planted frames; drift: the largest "
              "distance a planted ankle moves from where it landed; penetration: the deepest "
              "ankle below the planted height; before = the raw transfer, after = with the "
              "foot-contact clean-up (core.foot_contact, detecting contacts itself on the "
              "retargeted legs). Shares are of all foot-frames; \"detected outside gt\" is "
              "the share of the detector's contact frames that gt does not call planted "
              "(mostly heel-off). Core only, no Blender; per-clip JSON in the work folder.", ""]
    lines += _table_retarget(rows_retarget, context)
    lines += ["", "### Foot contact on our reconstruction", "",
              "What Build Skeleton keys (Foot Contact on, the default): each 3D row's skeleton "
              "in its own world frame, raw (before) and after "
              "core.foot_contact.clean_foot_contact, which detects the contacts itself; slide "
              "and drift as above, on the frames gt.json has the foot planted.", ""]
    lines += _table_feet(rows_feet) if rows_3d else ["No 3D rows in this run."]
    lines += ["", f"Tracks of this run: `{context['work']}` (not kept in the project).", ""]
    return "\n".join(lines)
