"""The 3D rows of the benchmark page (issue 3): the reconstruction alone and end to end.

    run_3d(case_dir, tracks_path, gt_tracks_path, out_dir) -> list of row dicts
    python benchmarks/reconstruction.py CASE_DIR --gt-tracks T.json [--tracks T.json]
                                        --out-dir D [--height H]

For each source of 2D ("gt-2d": tracks made from gt.json, confidence 1; "tracked": our
tracker's tracks), solve with the true focal length of gt.json for the paper's method alone and
with each addition switched on in turn, then with the focal length estimated instead of given,
then the full method at the solver's default height (1.75 m) to show what a wrong height costs.
Every row names the skeleton.json it scored ("skeleton"), so benchmarks/run.py re-scores it with
core.sample.metrics and ../shared/bench/score.py. The subject's height (a user input: an animator types
the actor's height) is the actor's stature measured from gt.json (actor_stature_m), or --height.
"""

import argparse
import json
import os
import sys
import time

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if REPO not in sys.path:
    sys.path.insert(0, REPO)

import numpy as np  # noqa: E402

from core.skeleton.camera import CameraSpec  # noqa: E402
from core.errors import VidmocapError  # noqa: E402
from core.io.formats import read_tracks, write_skeleton  # noqa: E402
from core.sample.metrics import score_3d  # noqa: E402
from core.skeleton.reconstruct import SolveOptions  # noqa: E402
from core.skeleton.solve import solve  # noqa: E402
from core.body import BONES, JOINTS  # noqa: E402
from core.skeleton.bone_lengths import (STATURE_BONES, STATURE_PAIRS,  # noqa: E402
                                        STATURE_REST_FRACTION, stature_of)

PAPER = dict(p3p_seed=False, clip_lengths=False, clip_depth_choice=False, refine=False,
             leg_jitter_cap=False, planted_feet=False, torso_repair=False, torso_pose=False,
             leg_agreement=False)
NO_LEG_LIMITS = dict(leg_abduction_limit=False, knee_hinge_limit=False)
CLIP_WIDE = dict(PAPER, p3p_seed=True, clip_lengths=True, clip_depth_choice=True)
# (variant name, options, focal given?): each row adds one thing to the row before
VARIANTS = (
    ("paper", PAPER, True),
    ("+ P3P seed", dict(PAPER, p3p_seed=True), True),
    ("+ clip bone lengths", dict(PAPER, p3p_seed=True, clip_lengths=True), True),
    ("+ clip-wide depth choice", dict(CLIP_WIDE, in_plane_choice=False, **NO_LEG_LIMITS), True),
    ("+ in-plane choice", dict(CLIP_WIDE, **NO_LEG_LIMITS), True),
    ("+ leg abduction and knee-hinge limits", CLIP_WIDE, True),
    ("+ leg jitter cap", dict(CLIP_WIDE, leg_jitter_cap=True), True),
    ("+ planted feet", dict(CLIP_WIDE, leg_jitter_cap=True, planted_feet=True), True),
    ("+ torso repair", dict(CLIP_WIDE, leg_jitter_cap=True, planted_feet=True, torso_repair=True),
     True),
    ("+ torso pose", dict(CLIP_WIDE, leg_jitter_cap=True, planted_feet=True, torso_repair=True,
                          torso_pose=True), True),
    ("+ leg agreement", dict(CLIP_WIDE, leg_jitter_cap=True, planted_feet=True, torso_repair=True,
                             torso_pose=True, leg_agreement=True), True),
    ("+ refinement", dict(refine_knee_hinge=False), True),
    ("+ knee hinge in the refinement (full)", {}, True),
    ("full, focal estimated", {}, False),
)
DEFAULT_HEIGHT_VARIANT = ("full, default height 1.75 m", {}, True)
DEFAULT_HEIGHT_M = 1.75
# ankle joint above the floor as a share of the standing height (core.body.REST_POSE_UNIT)
ANKLE_HEIGHT_SHARE = 0.039
# the share of frames on which the actor stands no taller than actor_stature_m's height (a high
# quantile, not the maximum: one frame's head-top or ankle error does not set it)
STANDING_QUANTILE = 0.95
# an actor whose head top never rises to this share of the height their bones stand for never
# stood up in the clip (a crawl: 0.42); the bench's mocap skeletons stand at 0.93-1.01 of it
NEVER_STOOD_SHARE = 0.85


def actor_stature_m(case_dir):
    """The actor's standing height from gt.json's world joints (Z up), metres: the head top's
    height above the lower ankle on the frames the actor stands tallest (its STANDING_QUANTILE
    over frames), divided by 1 - ANKLE_HEIGHT_SHARE (the ankle joint sits that share of the
    height above the floor); None without world joints. The median over frames understated it
    wherever the actor bends or crouches through most of a clip (bench call: 1.43 m, standing
    1.56 m), and the solve then shrank every bone.

    An actor who never stands up in the clip (a crawl) shows no standing height: where the
    head top never rises to NEVER_STOOD_SHARE of the height the actor's own bones stand for
    (``chain_stature_m``), that height is taken instead."""
    with open(os.path.join(case_dir, "gt.json"), encoding="utf-8") as f:
        joints = json.load(f)["joints"]
    if not all("xyz_world" in joints[name] for name in ("head_top", "ankle_l", "ankle_r")):
        return None
    head, left, right = (np.asarray(joints[name]["xyz_world"], dtype=np.float64)[:, 2]
                         for name in ("head_top", "ankle_l", "ankle_r"))
    rise = head - np.minimum(left, right)
    standing = float(np.quantile(rise, STANDING_QUANTILE) / (1.0 - ANKLE_HEIGHT_SHARE))
    chain = chain_stature_m(joints)
    if chain is not None and standing < NEVER_STOOD_SHARE * chain:
        return chain
    return standing


def chain_stature_m(joints):
    """The standing height (m) the actor's bones stand for in the solve's own measure
    (``core.skeleton.bone_lengths.stature_of``): the head, neck and spine, the mean thigh and
    shin, each its median 3D length over the frames, plus the rest of the height, a share
    STATURE_REST_FRACTION of it: H = sum / (1 - STATURE_REST_FRACTION). joints: gt.json's
    "joints"; None where a bone's world joints are missing."""
    ends = {name: (head, tail) for name, head, tail in BONES}
    names = list(STATURE_BONES) + [b for pair in STATURE_PAIRS for b in pair]
    if not all("xyz_world" in joints.get(j, {}) for b in names for j in ends[b]):
        return None
    length = {b: float(np.median(np.linalg.norm(
        np.asarray(joints[ends[b][1]]["xyz_world"], np.float64)
        - np.asarray(joints[ends[b][0]]["xyz_world"], np.float64), axis=1))) for b in names}
    # stature_of(lengths, H) = sum + STATURE_REST_FRACTION H = H, solved for H
    return stature_of(length, 0.0) / (1.0 - STATURE_REST_FRACTION)


def _truth(case_dir):
    with open(os.path.join(case_dir, "gt.json"), encoding="utf-8") as f:
        gt = json.load(f)
    if "xyz_cam" not in next(iter(gt["joints"].values())):
        return None, None
    xyz = np.stack([np.asarray(gt["joints"][j]["xyz_cam"], dtype=np.float64) for j in JOINTS], 1)
    return xyz, float(gt["camera"]["focal_px"])


def run_3d(case_dir, tracks_path, gt_tracks_path, out_dir, *, height_m=None, variants=VARIANTS):
    """Rows {"variant", "source", "mpjpe_mm", "pa_mpjpe_mm", "abs_mpjpe_mm", "accel_mm",
    "bone_spread_mm", "solve_seconds", "focal_px", "height_m", "skeleton"} for one case; []
    without 3D truth. height_m None: actor_stature_m (else 1.75 m); every variant is solved at
    that height, then DEFAULT_HEIGHT_VARIANT at 1.75 m."""
    truth, focal_px = _truth(case_dir)
    if truth is None:
        return []
    if height_m is None:
        height_m = actor_stature_m(case_dir) or DEFAULT_HEIGHT_M
    runs = [(variant, height_m) for variant in variants]
    runs.append((DEFAULT_HEIGHT_VARIANT, DEFAULT_HEIGHT_M))
    rows = []
    sources = [("gt-2d", gt_tracks_path), ("tracked", tracks_path)]
    for source, path in sources:
        if not path or not os.path.exists(path):
            continue
        tracks = read_tracks(path)
        for (name, options, focal_given), height in runs:
            camera = CameraSpec(focal_px=focal_px) if focal_given else None
            slug = "".join(c for c in name.strip("+ ").replace(" ", "-") if c not in ",()")
            skeleton_path = os.path.join(out_dir, f"{source}.{slug}.skeleton.json")
            start = time.perf_counter()
            try:
                skeleton = solve(tracks, camera=camera, height_m=height,
                                 options=SolveOptions(**options))
            except VidmocapError as err:
                rows.append({"variant": name, "source": source, "error": str(err)})
                continue
            seconds = time.perf_counter() - start
            write_skeleton(skeleton_path, skeleton)
            scores = score_3d(skeleton.xyz[:len(truth)], truth)
            rows.append({"variant": name, "source": source,
                         **{k: round(v, 2) for k, v in scores.items()},
                         "solve_seconds": round(seconds, 2),
                         "focal_px": round(float(skeleton.focal_px), 1),
                         "height_m": round(height, 3),
                         "skeleton": skeleton_path})
    return rows


def main(argv=None):
    parser = argparse.ArgumentParser(prog="benchmarks/reconstruction.py",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("case_dir")
    parser.add_argument("--gt-tracks", required=True, help="tracks.json made from gt.json")
    parser.add_argument("--tracks", help="our tracker's tracks.json")
    parser.add_argument("--out-dir", required=True)
    parser.add_argument("--height", type=float, default=None,
                        help="subject's height, m (default: the actor's stature from gt.json)")
    args = parser.parse_args(argv)
    os.makedirs(args.out_dir, exist_ok=True)
    for row in run_3d(args.case_dir, args.tracks, args.gt_tracks, args.out_dir,
                      height_m=args.height):
        print(json.dumps(row))


if __name__ == "__main__":
    main()
