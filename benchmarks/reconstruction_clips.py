"""The 3D solve per clip over every bench render, with and without the landmark model's cue.

    python benchmarks/reconstruction_clips.py --work DIR [--clips ../shared/bench/clips]
                                              [--made DIR] [--only NAME,...] [--skip-tracked]
                                              [--out docs/benchmark-3d.md]

For every case with 3D truth (real-goalkeeper has none; with --made also the project's made
cases, benchmarks/made_cases.py, rendered into that folder once), from two sources of 2D:
- "gt-2d": gt.json's 2D joints with the model's 3D run on the clip's images in crops from those
  joints (benchmarks/model_cue.py), so the rows measure the solve, not the tracker;
- "tracked": our fused tracker's tracks (core.tracks.tracker.track_clip, detector on, at their stored
  precision), cached in WORK/CASE/fused.tracks.json, carrying the model's 3D as it tracked.
From true 2D each case is solved as today (the model's fields dropped), with the cue at the true
focal length, with the focal length estimated (its estimate beside the true one) and with the
focal estimated at the default height 1.75 m; from our tracks with the cue at the true focal and
with the focal estimated at the default height (the end-to-end targets' rows). The subject's height is otherwise the actor's stature
(benchmarks.reconstruction.actor_stature_m). The anchor "BlazePose alone" is the model's world
landmarks, Procrustes-aligned per frame on the 12 limb joints (pa only: it has no camera).
Results go to WORK/reconstruction_clips.json and the page --out (generated; never edit by hand).
"""

import argparse
import dataclasses
import json
import os
import statistics
import sys
import time

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if REPO not in sys.path:
    sys.path.insert(0, REPO)

import numpy as np  # noqa: E402

from benchmarks.cases import find_cases, load_case  # noqa: E402
from benchmarks.model_cue import LIMB, model_cue_tracks  # noqa: E402
from benchmarks.reconstruction import DEFAULT_HEIGHT_M, actor_stature_m  # noqa: E402
from core.skeleton.camera import CameraSpec  # noqa: E402
from core.errors import VidmocapError  # noqa: E402
from core.io.formats import read_tracks, write_tracks  # noqa: E402
from core.sample.metrics import procrustes_align, score_3d  # noqa: E402
from core.skeleton.solve import solve  # noqa: E402
from core.tracks.tracker import stored_precision, track_clip  # noqa: E402
from core.io.video import open_video  # noqa: E402

TRACKS_FILE = "fused.tracks.json"
RESULTS_FILE = "reconstruction_clips.json"
# (variant key, label, with the model's cue, focal given, default height)
VARIANTS = (
    ("today", "today's solve (no cue), true focal", False, True, False),
    ("cue", "with the model's cue, true focal", True, True, False),
    ("cue_focal", "with the cue, focal estimated", True, False, False),
    ("cue_focal_1.75", "with the cue, focal estimated, default height", True, False, True),
)
# issue 13's targets, on the averages over the renders (mm)
TARGETS = {("gt-2d", "cue"): {"mpjpe_mm": 45.0, "pa_mpjpe_mm": 30.0},
           ("tracked", "cue"): {"mpjpe_mm": 70.0, "pa_mpjpe_mm": 50.0},
           ("tracked", "cue_focal_1.75"): {"mpjpe_mm": 80.0}}
# the focal estimate's source (core.skeleton.focal_estimate) as the page's short tag
FOCAL_HOW = {"estimated (upright figure)": "upright", "estimated (bone lengths)": "bones",
             "fallback (50 mm)": "fallback"}
# no case over this from true 2D with the cue
GT_CASE_LIMIT_MM = 70.0


def fused_tracks(case, work):
    """Our fused tracker's tracks of ``case``, cached in WORK/CASE/fused.tracks.json."""
    path = os.path.join(work, case.name, TRACKS_FILE)
    if not os.path.exists(path):
        tracks = stored_precision(track_clip(open_video(case.clip_path), case.markers,
                                             detector="on"))
        os.makedirs(os.path.dirname(path), exist_ok=True)
        write_tracks(path, tracks)
    return read_tracks(path)


def model_alone_pa_mm(model_xyz, true_xyz):
    """pa-mpjpe (mm) of the model's 3D (F, 16, 3) on the 12 limb joints, each frame aligned by
    a similarity to the truth; frames without the model's 3D are left out (None if none)."""
    errors = [np.linalg.norm(procrustes_align(m[LIMB], g[LIMB]) - g[LIMB], axis=1).mean()
              for m, g in zip(model_xyz, true_xyz) if np.isfinite(m[LIMB]).all()]
    return float(np.mean(errors) * 1000) if errors else None


def solve_rows(case, tracks, source, height_m, variants=None):
    """One row per VARIANTS entry (or those keyed in ``variants``) for ``tracks``: mpjpe, pa,
    accel (mm), focal_px, seconds."""
    rows = []
    plain = dataclasses.replace(tracks, model_presence=None, model_xyz=None)
    for key, _label, with_cue, focal_given, default_height in VARIANTS:
        if variants is not None and key not in variants:
            continue
        camera = CameraSpec(focal_px=case.camera["focal_px"]) if focal_given else None
        start = time.perf_counter()
        try:
            skeleton = solve(tracks if with_cue else plain, camera=camera,
                             height_m=DEFAULT_HEIGHT_M if default_height else height_m)
        except VidmocapError as err:
            rows.append({"case": case.name, "source": source, "variant": key, "error": str(err)})
            continue
        scores = score_3d(skeleton.xyz[:len(case.true_xyz)], case.true_xyz)
        rows.append({"case": case.name, "source": source, "variant": key,
                     **{k: round(scores[k], 2) for k in ("mpjpe_mm", "pa_mpjpe_mm", "accel_mm")},
                     "focal_px": round(float(skeleton.focal_px), 1),
                     "focal_source": skeleton.extra["focal"]["source"],
                     "seconds": round(time.perf_counter() - start, 1)})
    return rows


# the tracked rows solved (the end-to-end targets' rows; the others are the gt-2d rows')
TRACKED_VARIANTS = ("cue", "cue_focal_1.75")


def run_case(case, work, source, *, log=print):
    """The rows of one case from one source ("gt-2d": with the anchor row; "tracked")."""
    height = actor_stature_m(case.folder) or DEFAULT_HEIGHT_M
    if source == "gt-2d":
        gt = model_cue_tracks(case, work)
        rows = [{"case": case.name, "source": "gt-2d", "variant": "blazepose_alone",
                 "pa_mpjpe_mm": round(model_alone_pa_mm(gt.model_xyz, case.true_xyz), 2),
                 "true_focal_px": round(float(case.camera["focal_px"]), 1),
                 "height_m": round(height, 3)}]
        rows += solve_rows(case, gt, "gt-2d", height)
    else:
        rows = solve_rows(case, fused_tracks(case, work), "tracked", height,
                          variants=TRACKED_VARIANTS)
    log(f"{case.name}: " + ", ".join(f"{r['source']}/{r['variant']} {r.get('mpjpe_mm', '-')}"
                                     for r in rows if r["variant"] != "blazepose_alone"))
    return rows


def _num(value, digits=1):
    return "-" if value is None else f"{value:.{digits}f}"


def _averages(rows, source, made):
    """The averages table of one source over the bench's renders (``made`` False, with issue
    13's targets) or the made cases (markdown lines; none where the group has no row)."""
    group = [r for r in rows if bool(r.get("made")) == made and r["source"] == source]
    if not group:
        return []
    title = "made cases" if made else "bench renders"
    lines = ["", f"| variant ({title}) | mpjpe | pa | accel | worst mpjpe | target |",
             "|---|---|---|---|---|---|"]
    for key, label, *_rest in VARIANTS:
        mine = [r for r in group if r["variant"] == key and "error" not in r]
        failed = sum(1 for r in group if r["variant"] == key and "error" in r)
        if not mine:
            continue
        mean = {k: statistics.fmean(r[k] for r in mine)
                for k in ("mpjpe_mm", "pa_mpjpe_mm", "accel_mm")}
        worst = max(mine, key=lambda r: r["mpjpe_mm"])
        # issue 13's targets are on the bench's renders
        target = {} if made else TARGETS.get((source, key), {})
        verdict = [f"{k} <= {v:.0f}: {'met' if mean[k] <= v else 'not met'}"
                   for k, v in target.items()]
        if source == "gt-2d" and key == "cue" and not made:
            verdict.append(f"no case over {GT_CASE_LIMIT_MM:.0f}: "
                           f"{'met' if worst['mpjpe_mm'] <= GT_CASE_LIMIT_MM else 'not met'}")
        if failed:
            verdict.append(f"failed on {failed} clip(s)")
        lines.append(f"| {label} | {mean['mpjpe_mm']:.1f} | {mean['pa_mpjpe_mm']:.1f} | "
                     f"{mean['accel_mm']:.2f} | {worst['mpjpe_mm']:.1f} ({worst['case']}) | "
                     f"{'; '.join(verdict) or '-'} |")
    return lines


def render(rows):
    """The page: per-clip tables and the averages with issue 13's targets (markdown lines)."""
    cases = list(dict.fromkeys(r["case"] for r in rows))
    get = {(r["case"], r["source"], r["variant"]): r for r in rows}
    lines = ["# Benchmark: 3D solve per clip, with the landmark model's depth cue", "",
             "Generated by `python benchmarks/reconstruction_clips.py` (never edit by hand); "
             "how the rows are made: that module's docstring. mpjpe / pa in mm; f: focal "
             "length in pixels. Every render case of ../shared/bench/clips with 3D truth, then "
             "the project's made cases (benchmarks/made_cases.py) where they were run, averaged "
             "apart.", ""]
    for source in ("gt-2d", "tracked"):
        if not any(r["source"] == source and r["variant"] != "blazepose_alone" for r in rows):
            continue
        lines += [f"## From {'true 2D (+ the model run on the images)' if source == 'gt-2d' else 'our fused tracker'}", "",
                  "| clip | today mpjpe / pa | cue mpjpe / pa / accel | cue, f estimated: "
                  "mpjpe, f / true f | cue, f estimated, 1.75 m: mpjpe, f (how) | "
                  "BlazePose alone pa |",
                  "|---|---|---|---|---|---|"]
        for name in cases:
            today, cue = get.get((name, source, "today"), {}), get.get((name, source, "cue"), {})
            est = get.get((name, source, "cue_focal"), {})
            default = get.get((name, source, "cue_focal_1.75"), {})
            anchor = get.get((name, "gt-2d", "blazepose_alone"), {})
            lines.append(
                f"| {name} | {_num(today.get('mpjpe_mm'))} / {_num(today.get('pa_mpjpe_mm'))} | "
                f"{_num(cue.get('mpjpe_mm'))} / {_num(cue.get('pa_mpjpe_mm'))} / "
                f"{_num(cue.get('accel_mm'), 2)} | {_num(est.get('mpjpe_mm'))}, "
                f"{_num(est.get('focal_px'), 0)} / {_num(anchor.get('true_focal_px'), 0)} | "
                f"{_num(default.get('mpjpe_mm'))}, {_num(default.get('focal_px'), 0)} "
                f"({FOCAL_HOW.get(default.get('focal_source'), '-')}) | "
                f"{_num(anchor.get('pa_mpjpe_mm')) if source == 'gt-2d' else '-'} |")
        for made in (False, True):
            lines += _averages(rows, source, made)
        if source == "gt-2d":
            anchors = [r["pa_mpjpe_mm"] for r in rows if r["variant"] == "blazepose_alone"
                       and not r.get("made")]
            if anchors:
                lines.append(f"| BlazePose's world landmarks alone (12 limb joints, bench "
                             f"renders) | - | {statistics.fmean(anchors):.1f} | - | - | - |")
        lines.append("")
    return lines


def main(argv=None):
    parser = argparse.ArgumentParser(prog="benchmarks/reconstruction_clips.py",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("--clips", default=os.path.join(os.path.dirname(REPO), "shared", "bench",
                                                        "clips"))
    parser.add_argument("--made", default="",
                        help="also the made cases (benchmarks/made_cases.py), rendered here once")
    parser.add_argument("--only", default="")
    parser.add_argument("--work", required=True)
    parser.add_argument("--skip-tracked", action="store_true")
    parser.add_argument("--out", default=os.path.join(REPO, "docs", "benchmark-3d.md"))
    args = parser.parse_args(argv)
    only = {n for n in args.only.split(",") if n}
    made_folders = []
    if args.made:
        from benchmarks.made_cases import make_all
        made_folders = make_all(args.made, log=print)
    folders = find_cases(args.clips) + made_folders
    cases = [case for case in map(load_case, folders)
             if case.true_xyz is not None and (not only or case.name in only)]
    rows = []
    # every case from true 2D first, then from our tracks; the page is rewritten after each
    made = {os.path.basename(os.path.normpath(f)) for f in made_folders}
    for source in ("gt-2d",) + (() if args.skip_tracked else ("tracked",)):
        for case in cases:
            rows += [{**row, "made": case.name in made}
                     for row in run_case(case, args.work, source,
                                         log=lambda line: print(line, flush=True))]
            with open(os.path.join(args.work, RESULTS_FILE), "w", encoding="utf-8") as f:
                json.dump(rows, f, indent=1)
            with open(args.out, "w", encoding="utf-8") as f:
                f.write("\n".join(render(rows)) + "\n")


if __name__ == "__main__":
    main()
