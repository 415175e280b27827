"""docs/benchmark.md: the page benchmarks/run.py writes from its measurements (never edited by hand)."""

import statistics

import cv2
import numpy as np

LABELS = {"vidmocap": "vidmocap (ours, detector on)",
          "vidmocap-fast": "vidmocap, detector fast (the model on every other frame)",
          "vidmocap-off": "vidmocap, detector off (the paper's tracker)",
          "model-alone": "landmark model alone", "mediapipe": "MediaPipe Pose 0.10.21",
          "lk": "OpenCV pyramidal LK", "blender-default": "Blender default",
          "blender-tuned": "Blender tuned"}
SHORT = {"vidmocap": "ours on", "vidmocap-fast": "ours fast", "vidmocap-off": "ours off",
         "model-alone": "model alone",
         "mediapipe": "MediaPipe", "lk": "LK", "blender-default": "Blender default",
         "blender-tuned": "Blender tuned"}
OURS = ("vidmocap", "vidmocap-fast", "vidmocap-off")
# each of our methods' `--detector` setting (core.tracks.options.DETECTORS)
DETECTOR = {"vidmocap": "on", "vidmocap-fast": "fast", "vidmocap-off": "off"}
ANCHORS = ("lk", "blender-default", "blender-tuned")
NO_16 = ("mediapipe",)  # methods scored on the 14 shared joints only
# issue 12's targets
TARGET_PCK20 = 0.95
TARGET_WORST = 0.85
TARGET_LOST = 0.02
TARGET_ABOVE_MEDIAPIPE = 0.05
TARGET_REAL = {"real-goalkeeper": 0.65}
TARGET_FPS = 15.0
TARGET_FPS_RATIO = 0.8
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


def is_render(case):
    """A rendered case (it has 3D truth); the others are real footage."""
    return case.true_xyz is not None


def _cell(row, joints, key):
    """row's metric ``key`` on 16 joints (its own keys) or 14 (row["j14"]); None where the
    method is not scored on 16."""
    if joints == 16:
        return None if row["method"] in NO_16 else row.get(key)
    return row["j14"].get(key)


def _table_2d(cases, rows):
    lines = ["| clip | frames, size, torso | method | pck10 | pck20 | lost | mean_err | "
             "pck20 visible / occluded | pck20 / lost on 14 | fps (tracking only): wall / CPU |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    by_case = {c.name: c for c in cases}
    for row in rows:
        case = by_case[row["case"]]
        size = f"{len(case.frames)}, {case.image_size[0]}x{case.image_size[1]}, {row['torso_px']:.0f} px"
        split = f"{_num(row.get('pck20_visible'), 3)} / {_num(row.get('pck20_occluded'), 3)}"
        name = LABELS[row["method"]]
        if row["method"] in OURS:
            name = f"**{name}**"
        cells = [_num(_cell(row, 16, k), 3) for k in ("pck10", "pck20", "lost", "mean_err")]
        if row["method"] in NO_16:
            split = "-"
        fps = (f"failed: {row['failed'].replace('|', '/')[:160]}" if row.get("failed") else
               f"{row['fps']:.1f} / {row['fps_cpu']:.1f}")
        lines.append(f"| {case.name} | {size} | {name} | " + " | ".join(cells) + f" | {split} | "
                     f"{row['j14']['pck20']:.3f} / {row['j14']['lost']:.3f} | {fps} |")
    return lines


def _compact(cases, rows, joints):
    """One row per clip, one "pck20 / lost" column per method, on 16 or 14 joints."""
    methods = [m for m in dict.fromkeys(r["method"] for r in rows)
               if joints == 14 or m not in NO_16]
    if not methods:
        return ["No method of this run is scored on 16 joints."]
    by = {(r["case"], r["method"]): r for r in rows}
    lines = ["| clip | " + " | ".join(SHORT[m] for m in methods) + " |",
             "|---|" + "---|" * len(methods)]
    for group, label in ((True, "render"), (False, "real")):
        mine = [c for c in cases if is_render(c) == group]
        for case in mine:
            cells = []
            for m in methods:
                r = by.get((case.name, m))
                cells.append("-" if r is None else
                             f"{_cell(r, joints, 'pck20'):.3f} / {_cell(r, joints, 'lost'):.3f}"
                             + (" (failed)" if r.get("failed") else ""))
            lines.append(f"| {case.name} | " + " | ".join(cells) + " |")
        if mine:
            cells = []
            for m in methods:
                got = [by[(c.name, m)] for c in mine if (c.name, m) in by]
                cells.append("-" if not got else
                             f"**{statistics.fmean(_cell(r, joints, 'pck20') for r in got):.3f} / "
                             f"{statistics.fmean(_cell(r, joints, 'lost') for r in got):.3f}**")
            lines.append(f"| **mean over the {len(mine)} {label} case(s)** | " + " | ".join(cells)
                         + " |")
    return lines


def _averages(cases, rows, methods):
    lines = ["| cases | method | pck20 / lost on 16 | pck20 / lost on 14 | pck10 | mean_err | "
             "fps wall / CPU (mean over clips) |", "|---|---|---|---|---|---|---|"]
    render = {c.name for c in cases if is_render(c)}
    for group, label in ((True, "render"), (False, "real")):
        for method in methods:
            mine = [r for r in rows if r["method"] == method and (r["case"] in render) == group]
            if not mine:
                continue

            def mean(joints, key):
                values = [_cell(r, joints, key) for r in mine]
                return None if None in values else statistics.fmean(values)
            on16 = (f"{mean(16, 'pck20'):.3f} / {mean(16, 'lost'):.3f}"
                    if method not in NO_16 else "-")
            timed = [r for r in mine if not r.get("failed")]
            fps = statistics.fmean(r["fps"] for r in timed) if timed else float("nan")
            fps_cpu = statistics.fmean(r["fps_cpu"] for r in timed) if timed else float("nan")
            lines.append(f"| {label} ({len(mine)}) | {LABELS[method]} | {on16} | "
                         f"{mean(14, 'pck20'):.3f} / {mean(14, 'lost'):.3f} | "
                         f"{_num(mean(16, 'pck10') if method not in NO_16 else mean(14, 'pck10'), 3)} | "
                         f"{_num(mean(16, 'mean_err') if method not in NO_16 else mean(14, 'mean_err'), 3)} | "
                         f"{fps:.1f} / {fps_cpu:.1f} |")
    return lines


def _per_joint(rows, ours):
    ours = [r for r in rows if r["method"] == ours]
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


BENCH_FIVE = ("walk", "run-side", "wave", "cmu-walk", "real-goalkeeper")


def _best_anchor_table(cases, rows, ours):
    mine = {r["case"]: r for r in rows if r["method"] == ours}
    best = best_anchors(cases, rows)
    if not best or not mine:
        return []
    lines = [f"Best of Blender's tracker and LK per clip against {LABELS[ours]} (16 joints):", "",
             "| clip | best anchor | its pck20 | ours pck20 | ours - best |", "|---|---|---|---|---|"]
    for name, row in best.items():
        m = mine.get(name)
        lines.append(f"| {name} | {LABELS[row['method']]} | {row['pck20']:.3f} | "
                     f"{_num(m['pck20'] if m else None, 3)} | "
                     f"{_num(m['pck20'] - row['pck20'] if m else None, 3)} |")
    lines.append(f"| **average** | | {statistics.fmean(r['pck20'] for r in best.values()):.3f} | "
                 f"{_num(statistics.fmean(r['pck20'] for r in mine.values()), 3)} | |")
    return lines + [""]


def _targets(cases, rows, memory, speed, method):
    """Issue 12's numbers to reach, judged on one of our methods' rows of this run."""
    ours = {r["case"]: r for r in rows if r["method"] == method}
    if not ours:
        return [f"{LABELS[method]} was not run: no targets judged."]
    render = [c.name for c in cases if is_render(c) and c.name in ours]
    lines = ["| target | measured | |", "|---|---|---|"]
    if render:
        pck20 = statistics.fmean(ours[n]["pck20"] for n in render)
        lost = statistics.fmean(ours[n]["lost"] for n in render)
        worst = min(render, key=lambda n: ours[n]["pck20"])
        lines += [f"| pck20 >= {TARGET_PCK20:.2f} on average over the {len(render)} render cases "
                  f"(16 joints) | {pck20:.3f} | {_met(pck20 >= TARGET_PCK20)} |",
                  f"| no render case under {TARGET_WORST:.2f} | worst {worst} "
                  f"{ours[worst]['pck20']:.3f} | {_met(ours[worst]['pck20'] >= TARGET_WORST)} |",
                  f"| lost <= {TARGET_LOST:.2f} on average over the render cases | {lost:.3f} | "
                  f"{_met(lost <= TARGET_LOST)} |"]
    mediapipe = {r["case"]: r for r in rows if r["method"] == "mediapipe"}
    for group, label in ((True, "render"), (False, "real")):
        shared = [c.name for c in cases if c.name in ours and c.name in mediapipe
                  and is_render(c) == group]
        if not shared:
            continue
        margin = statistics.fmean(ours[n]["j14"]["pck20"] - mediapipe[n]["j14"]["pck20"]
                                  for n in shared)
        below = [n for n in shared if ours[n]["j14"]["pck20"] < mediapipe[n]["j14"]["pck20"]]
        lines.append(f"| above MediaPipe by >= {TARGET_ABOVE_MEDIAPIPE:.2f} pck20 on the 14 shared "
                     f"joints on average over the {len(shared)} {label} case(s), and not below it "
                     f"on any | margin {margin:+.3f}; below on: {', '.join(below) or 'none'} | "
                     f"{_met(margin >= TARGET_ABOVE_MEDIAPIPE and not below)} |")
    for name, target in TARGET_REAL.items():
        if name in ours:
            lines.append(f"| {name} pck20 >= {target:.2f} | {ours[name]['pck20']:.3f} | "
                         f"{_met(ours[name]['pck20'] >= target)} |")
    five = [n for n in BENCH_FIVE if n in ours]
    if method == "vidmocap-off" and five:
        lines.append(f"| detector off: no worse than main on the five first bench clips (main's own "
                     f"page has its numbers) | mean pck20 over {', '.join(five)}: "
                     f"{statistics.fmean(ours[n]['pck20'] for n in five):.3f} | compare |")
    timed = [r for r in speed if r["method"] == method and r.get("fps")]
    if timed:
        slowest = min(timed, key=lambda r: r["fps"])
        lines.append(f"| `python -m core track` as a whole process, one core, >= {TARGET_FPS:.0f} fps "
                     f"on every {TARGET_SIZE[0]}x{TARGET_SIZE[1]} case (slowest: {slowest['case']}) "
                     f"| {slowest['fps']:.1f} | {_met(slowest['fps'] >= TARGET_FPS)} |")
        theirs = {r["case"]: r for r in speed if r["method"] == "mediapipe" and r.get("fps")}
        pairs = [(r, theirs[r["case"]]) for r in timed if r["case"] in theirs]
        if pairs:
            ratios = [a["fps"] / b["fps"] for a, b in pairs]
            lines.append(f"| >= {TARGET_FPS_RATIO:.1f}x MediaPipe's own pipeline pinned the same way, "
                         f"same run (lowest ratio over {len(pairs)} cases; mean {statistics.fmean(ratios):.2f}) "
                         f"| {min(ratios):.2f} | {_met(min(ratios) >= TARGET_FPS_RATIO)} |")
    if memory:
        small, large, extra, limit, flat = memory_flatness(memory)
        lines.append(f"| memory flat in clip length (peak growth {small['frames']} -> "
                     f"{large['frames']} frames < {limit:.1f} MiB) | {extra:+.1f} MiB | {_met(flat)} |")
    return lines


def _speed(speed, context):
    if context.get("skip_speed"):
        return ["Skipped (--skip-speed)."]
    if not speed:
        return [f"No {TARGET_SIZE[0]}x{TARGET_SIZE[1]} case in this run, or no timed method."]
    methods = list(dict.fromkeys(r["method"] for r in speed))
    by = {(r["case"], r["method"]): r for r in speed}
    names = list(dict.fromkeys(r["case"] for r in speed))
    ratio_of = [m for m in OURS if m in methods] if "mediapipe" in methods else []
    lines = ["| clip (frames) | " + " | ".join(f"{SHORT[m]} fps" for m in methods)
             + "".join(f" | {SHORT[m]} / MediaPipe" for m in ratio_of) + " |",
             "|---|" + "---|" * (len(methods) + len(ratio_of))]
    for name in names:
        cells = [("failed" if by[(name, m)].get("failed") else _num(by[(name, m)]["fps"], 1))
                 if (name, m) in by else "-" for m in methods]
        for m in ratio_of:
            a, b = by.get((name, m)), by.get((name, "mediapipe"))
            cells.append(_num(a["fps"] / b["fps"], 2) if a and b and a.get("fps") and b.get("fps")
                         else "-")
        frames = next(r["frames"] for r in speed if r["case"] == name)
        lines.append(f"| {name} ({frames}) | " + " | ".join(cells) + " |")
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
        return ["Not measured in this run (it needs our tracker and the clip "
                f"{context['memory_clip']!r})."]
    lines = [f"Our tracker streams the first N frames of a longer clip made from "
             f"{context['memory_clip']} played forwards and backwards (a temporary mp4v movie "
             "read by core.io.video, the real streaming reader), one process per N, pinned to one "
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
    # per clip, the full solve's rows only; every variant's rows per clip are in
    # WORK/results.json, and the ablation is read from the averages below
    lines = ["Per clip, the full solve (every variant's rows per clip: WORK/results.json):", "",
             "| clip | variant | from | " + " | ".join(columns) + " |",
             "|---|---|---|" + "---|" * len(columns)]
    for r in rows_3d:
        if "full" not in r.get("variant", ""):
            continue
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


def _case_sources(cases, context):
    """Where this run's cases come from (the bench's clips, extra folders, made cases)."""
    names = {c.name for c in cases}
    made = [n for n in context.get("made_cases", ()) if n in names]
    extra = [n for n in context.get("extra_cases", ()) if n in names]
    bench = len(cases) - len(made) - len(extra)
    lines = ["", f"Cases: {bench} from the bench's clips ({context.get('clips_dir', '../shared/bench/clips')})"]
    if made:
        lines[-1] += (f"; {len(made)} made by the project (benchmarks/made_cases.py, rendered into "
                      f"the work folder): {', '.join(made)} (two-people: three people, the marked "
                      "one the smallest and passed in front of; passers-by: one of the marked "
                      "one's size passes in front; pass-in-front, near-crossing, waver-passed, "
                      "two-crossings: more crossings; bend-over, bow, bow-side, scoop-left, "
                      "arms-raised, cartwheel, crawl and crawl-side: motions the bench's renders "
                      "lack)")
    if extra:
        lines[-1] += f"; {len(extra)} from --extra folders: {', '.join(extra)}"
    lines[-1] += "."
    return lines


def _load_note(context):
    """The load averages (1, 5, 15 min) at the start and the end, flagged when the machine was busy."""
    start, end = context["load_before"], context["load_after"]
    busy = max(start[0], end[0]) > 0.5 * context["nproc"]
    return (f"load average (1, 5, 15 min) {start[0]:.2f}, {start[1]:.2f}, {start[2]:.2f} at the "
            f"start, {end[0]:.2f}, {end[1]:.2f}, {end[2]:.2f} at the end"
            + ("; **the machine was busy with other work: frames per second are low and "
               "comparable only within this run**" if busy else
               " (frames per second are only comparable on a quiet machine)"))


def render(cases, rows, rows_3d, memory, context, *, rows_retarget=(), rows_feet=(),
           rows_speed=()):
    """The whole page as Markdown text (rows_retarget: benchmarks.retarget.run_retarget's;
    rows_feet: run.foot_contact_rows'; rows_speed: run.measure_speed's)."""
    methods = list(dict.fromkeys(r["method"] for r in rows))
    ours = context.get("ours") or "vidmocap"
    checked = "checked against ../shared/bench/score.py on every file of this run: all agree " \
        "within score.py's rounding" if context["score_py"] else \
        "NOT checked against score.py (../shared/bench/score.py was not found)"
    lines = [
        "# Benchmark: 2D joint tracking (and 3D reconstruction)", "",
        "Generated by `benchmarks/run.py`; do not edit by hand, re-run it.", "",
        f"- Command: `{context['command']}`",
        f"- Date: {context['started']:%Y-%m-%d %H:%M} UTC to {context['finished']:%H:%M} UTC",
        f"- Machine: {context['nproc']} CPUs ({context['cpu_model']}); every measurement pinned to "
        f"CPU {context['cpu']}; {_load_note(context)}",
        f"- Software: {_versions()}",
        f"- Scores: core.sample.metrics, {checked}.", "",
        "## How it is measured", "",
        "Every method starts from the same frame-one markers (markers.json, 16 joints) and tracks "
        "to the clip's last frame. Metrics as in ../shared/bench/README.md, over frames 2..N and "
        "the joints gt.json scores: torso = median true neck-to-pelvis length; pck10 / pck20 = "
        "share of joint-frames within 0.1 / 0.2 torso; lost = share more than 0.5 torso off; "
        "mean_err = mean error / torso, each capped at 2. Every method is scored on the case's "
        "scored joints (16; real-goalkeeper's gt.json scores 13) and on the 14 MediaPipe maps "
        "(all but head_top and chest), both checked against score.py (the 14 through a copy of "
        "gt.json listing them in `scored_joints`). Render cases (3D truth) and real footage are "
        "averaged apart. A method that fails on a case (the process crashes or stops with an "
        "error) has every joint after frame 1 lost there, and the table says so.", "",
        "- **vidmocap (ours, detector on)**: `core.tracks.tracker.track_clip(..., detector=\"on\")`, "
        "the paper's tracker fused with the BlazePose landmark model on every frame, default "
        "options.",
        "- **vidmocap, detector fast**: `track_clip(..., detector=\"fast\")`, the same with the "
        "model on every other frame (the frame between fused with its answers either side).",
        "- **vidmocap, detector off**: `track_clip(..., detector=\"off\")`, the paper's tracker "
        "alone (Kalman + morph-blocks).",
        "- **landmark model alone** (`benchmarks/anchors_model.py`): the BlazePose GHUM full "
        "landmark model (core.tracks.landmarks, OpenCV DNN) on a crop turned to the body's axis from the "
        "previous frame's alignment points (MediaPipe's rule), started from the frame-one "
        "markers; each joint's offset from its landmark fixed on frame one in the body's frame "
        "(scaled by the torso); the left/right labelling nearest the previous frame. No Kalman, "
        "no blocks, no re-detection.",
        f"- **MediaPipe Pose {context.get('mediapipe_version', '0.10.21')}** "
        "(`benchmarks/anchors_mediapipe.py`, in a venv of its own): the legacy "
        "`mp.solutions.pose` solution, model_complexity=1, video mode, default confidences; it "
        "picks the person itself (it gets no markers). Its 12 limb joints are its landmarks, "
        "neck and pelvis core.tracks.landmarks' stand-ins (the shoulders' centre raised by a fifth of "
        "the trunk, the hips' centre); a frame without a person counts as lost. Scored on 14 "
        "joints only.",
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
        ] + _case_sources(cases, context) + ["", "## pck20 / lost per clip, 16 joints", ""]
    lines += _compact(cases, rows, 16)
    lines += ["", "## pck20 / lost per clip, the 14 joints MediaPipe maps", ""]
    lines += _compact(cases, rows, 14)
    lines += ["", "## Averages, render cases and real footage apart", ""]
    lines += _averages(cases, rows, methods)
    for method in [m for m in OURS if m in methods]:
        lines += ["", f"## Targets (issue 12): {LABELS[method]}", ""]
        lines += _targets(cases, rows, memory if method == ours else [], rows_speed, method)
    lines += ["", "## Speed: whole processes on one core", "",
              f"Every {TARGET_SIZE[0]}x{TARGET_SIZE[1]} case, one process after the other per "
              "case, each pinned to the same CPU (os.sched_setaffinity) with OpenCV "
              "(OPENCV_FOR_THREADS_NUM, and MediaPipe's cv2.setNumThreads) and OpenMP/BLAS at one "
              "thread: `python -m core track CLIP --markers ... --out ... --detector on|fast|off` "
              "(start-up, model loading, decoding and writing included) and MediaPipe's pipeline "
              "(benchmarks/mediapipe_pose.py --stream in its venv: start-up, decoding and the pose "
              "solution). fps = (frames - 1) / the process's wall time.", ""]
    lines += _speed(rows_speed, context)
    lines += ["", "## 2D tracking, per clip and method, in full", ""]
    lines += _table_2d(cases, rows)
    anchor_lines = _best_anchor_table(cases, rows, ours)
    if anchor_lines:
        lines += ["", "## Against Blender's tracker and LK", ""] + anchor_lines
    lines += ["", f"## {LABELS.get(ours, ours)}: pck20 per joint (scored joints only)", ""]
    lines += _per_joint(rows, ours)
    lines += ["", "## Memory against clip length", ""]
    lines += _memory(memory, context)
    lines += ["", "## 3D reconstruction (issue 3; `benchmarks/reconstruction.py`)", "",
              "Rows \"gt-2d\" reconstruct from tracks made from gt.json (the reconstruction "
              "alone); rows \"tracked\" from our tracker's tracks of the same run. "
              "bone_spread_mm = mean over the 15 bones of the standard deviation over frames of "
              "the bone's length. The solves run in run.py's own process (not pinned to one CPU); "
              "extra columns are what run_3d reports beside the metrics. The subject's height "
              "(the solver's height_m, a user input: an animator types the actor's height) is the "
              "actor's stature measured from gt.json: the head top's height above the lower ankle "
              "(world Z) on the frames the actor stands tallest (its 0.95 quantile over frames), "
              "divided by 0.961 (the ankle joint sits "
              "0.039 of the height above the floor in core.body's proportions); column "
              "height_m. The row \"full, default height 1.75 m\" solves at the solver's default "
              "height instead: what a wrong height costs.", "",
              "Per clip over every render, with the landmark model's depth cue, the focal "
              "length estimated against the true one, and BlazePose's own 3D alone: "
              "[benchmark-3d.md](benchmark-3d.md) (`python benchmarks/reconstruction_clips.py "
              "--work DIR`).", ""]
    lines += _table_3d(rows_3d, context)
    lines += ["", "## Retargeting and foot contact (issue 5; `benchmarks/retarget.py`)", "",
              "The clip's ground-truth joints (gt.json, world, Z up) retargeted with "
              "core.retarget.maths onto the character of the clip's source BVH (../shared/bench/bvh: "
              "its bones and lengths, stood in a T-pose), and onto the same character with 10 % "
              "longer legs. Hands and feet mm: mean distance of the retargeted wrists and "
              "ankles from gt.json's, \"pose\" with both taken relative to their hip centre; "
              "with longer legs the absolute errors are the other character's size. Planted "
              "frames: a gt ankle slower than 0.1 m/s and within 2 cm of its planted height. "
              "Slide: mean horizontal ankle speed between planted frames; drift: the largest "
              "distance a planted ankle moves from where it landed; penetration: the deepest "
              "ankle below the planted height; before = the raw transfer, after = with the "
              "foot-contact clean-up (core.retarget.foot_contact, detecting contacts itself on the "
              "retargeted legs). Shares are of all foot-frames; \"detected outside gt\" is "
              "the share of the detector's contact frames that gt does not call planted "
              "(mostly heel-off). Core only, no Blender; per-clip JSON in the work folder.", ""]
    lines += _table_retarget(rows_retarget, context)
    lines += ["", "### Foot contact on our reconstruction", "",
              "What Build Skeleton keys (Foot Contact on, the default): each 3D row's skeleton "
              "in its own world frame, raw (before) and after "
              "core.retarget.foot_contact.clean_foot_contact, which detects the contacts itself; slide "
              "and drift as above, on the frames gt.json has the foot planted.", ""]
    lines += _table_feet(rows_feet) if rows_3d else ["No 3D rows in this run."]
    lines += ["", f"Tracks of this run: `{context['work']}` (not kept in the project).", ""]
    return "\n".join(lines)
