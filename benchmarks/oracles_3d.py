"""Which step of the 3D reconstruction loses the most: the full method with parts of the truth.

    python benchmarks/oracles_3d.py [--clips walk,run-side,wave,cmu-walk] [--work W --seeds N]

For each bench clip with 3D truth, from tracks made from gt.json (or, with --work, from our
tracker's tracks of benchmarks/e2e_jitter.py's cache in W, seeds 0 .. N-1, the mean over them;
run e2e_jitter.py with the same W first), with the true focal length and
the actor's stature (benchmarks.reconstruction.actor_stature_m), the full method's steps
(core.skeleton.reconstruct: bone lengths, key triangle, centre to fringe, refinement) run with one or
more of them replaced by the truth:
- lengths: every bone and the shoulder width at its median true length (left = right, the
  longer), instead of the clip's estimate;
- key: the true shoulders and chest on every frame, instead of choose_key_triangles;
- choice: in every group of core.skeleton.reconstruct.JOINT_GROUPS (or only those named after
  "choice:"), on every frame the candidate (near / far / in-plane per joint) closest to the
  truth relative to the group's anchor, instead of the Viterbi path.
Prints mpjpe / pa_mpjpe (mm) before and after the refinement, one line per combination. The
steps are core.skeleton.reconstruct.solve's (torso repair, torso pose included), with their defaults.
"""

import argparse
import os
import sys

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if REPO not in sys.path:
    sys.path.insert(0, REPO)

import numpy as np  # noqa: E402

from benchmarks.cases import load_case, tracks_from_ground_truth  # noqa: E402
from benchmarks.reconstruction import actor_stature_m  # noqa: E402
from core.skeleton import depth_choice  # noqa: E402
from core.skeleton.camera import CameraSpec, pixel_rays  # noqa: E402
from core.skeleton.key_triangle import KEY_INDEX, body_axes, choose_key_triangles  # noqa: E402
from core.sample.metrics import score_3d  # noqa: E402
from core.skeleton.bone_lengths import (clip_bone_lengths, length_jitter_px, symmetric,  # noqa: E402
                               table_lengths)
from core.skeleton.reconstruct import (AXES_SIGMA_S, BONE_BETWEEN, IN_PLANE_SHORTFALL,  # noqa: E402
                              JOINT_GROUPS, SolveOptions, _group_unary,
                              group_step_cost, smooth_tracks)
from core.skeleton.refine import refine_clip  # noqa: E402
from core.skeleton.torso_pose import choose_torso_axes  # noqa: E402
from core.skeleton.torso_repair import repair_torso  # noqa: E402
from core.body import BONES, JOINT_INDEX, KEY_TRIANGLE  # noqa: E402

CLIPS = os.path.join(os.path.dirname(REPO), "shared", "bench", "clips")
COMBINATIONS = ((), ("lengths",), ("key",), ("choice",), ("lengths", "key"),
                ("lengths", "choice"), ("key", "choice"), ("lengths", "key", "choice"),
                ("choice:torso",), ("choice:head",), ("choice:arm_l,arm_r",),
                ("choice:leg_l,leg_r",))


def true_lengths(truth):
    """{bone or "shoulder_width": m}: median over frames of the true joints' (F, 16, 3) spacing."""
    def spacing(a, b):
        return float(np.median(np.linalg.norm(truth[:, JOINT_INDEX[a]] - truth[:, JOINT_INDEX[b]],
                                              axis=1)))
    lengths = symmetric({name: spacing(head, tail) for name, head, tail in BONES})
    lengths["shoulder_width"] = spacing("shoulder_l", "shoulder_r")
    return lengths


def centre_to_fringe(key, xy, confidence, focal_px, principal_point, lengths, truth, oracle, fps):
    """core.skeleton.reconstruct._joints_from_key with the groups in ``oracle`` taking the candidate
    closest to the truth, at ``fps`` frames per second: (F, 16, 3) m."""
    frames = len(xy)
    xyz = np.empty((frames, 16, 3))
    xyz[:, KEY_INDEX] = key
    known = {name: key[:, k] for k, name in enumerate(KEY_TRIANGLE)}
    left, up = body_axes(key, smooth_frames=AXES_SIGMA_S * fps)
    rays = pixel_rays(xy, focal_px, principal_point)
    for name, chain in JOINT_GROUPS:
        joint_rays = {joint: rays[:, JOINT_INDEX[joint]] for joint, _p in chain}
        states, shortfall = depth_choice.group_states(
            joint_rays, known, chain,
            {joint: lengths[BONE_BETWEEN[frozenset((joint, parent))]] for joint, parent in chain},
            in_plane=True)
        anchor = known[chain[0][1]]
        if name in oracle:
            true_rel = np.stack([truth[:, JOINT_INDEX[joint]] - truth[:, JOINT_INDEX[chain[0][1]]]
                                 for joint, _p in chain], axis=1)
            path = (((states - anchor[:, None, None]) - true_rel[:, None]) ** 2).sum(
                axis=(2, 3)).argmin(axis=1)
        else:
            weight = confidence[:, [JOINT_INDEX[j] for j, _p in chain]].mean(axis=1)
            unary = weight[:, None] * (_group_unary(name, states, known, left, up)
                                       + shortfall / IN_PLANE_SHORTFALL ** 2)
            step = group_step_cost(name, states, joint_rays, known, weight, fps=fps)
            path, _cost = depth_choice.viterbi_second_order(
                states, unary, accel_sigma_m=SolveOptions().accel_sigma_m_per_s2 / fps ** 2,
                origin=anchor, step_cost=step)
        chosen = states[np.arange(frames), path]
        for k, (joint, _parent) in enumerate(chain):
            known[joint] = xyz[:, JOINT_INDEX[joint]] = chosen[:, k]
    return xyz


def solve_with_truth(case, parts, tracks):
    """((mpjpe, pa_mpjpe) before refinement, the same after) in mm for one case's tracks
    (core.io.formats.Tracks, at least as many frames as the truth; scored on the truth's)."""
    truth, height = case.true_xyz, actor_stature_m(case.folder)
    options = SolveOptions()
    focal_px = CameraSpec(focal_px=case.camera["focal_px"]).focal_in_pixels(tracks.image_size)
    principal_point = CameraSpec().principal_point_px(tracks.image_size)
    frames = len(truth)
    confidence = np.clip(tracks.confidence[:frames], 0.0, 1.0)
    xy = repair_torso(tracks.xy[:frames], confidence)
    smooth_xy = smooth_tracks(xy, confidence, options.track_sigma_s * tracks.fps)
    if "lengths" in parts:
        lengths = true_lengths(truth)
    else:
        lengths = clip_bone_lengths(smooth_xy, confidence, focal_px, principal_point,
                                    table_lengths(height), height, options=options,
                                    noise_px=length_jitter_px(xy, leg_cap=options.leg_jitter_cap),
                                    fps=tracks.fps)
    key = truth[:, KEY_INDEX] if "key" in parts else choose_key_triangles(
        smooth_xy, confidence, focal_px, principal_point, lengths,
        frame_numbers=np.arange(1, len(xy) + 1), fps=tracks.fps,
        torso_axes=choose_torso_axes(smooth_xy, confidence, focal_px, principal_point, lengths,
                                     fps=tracks.fps))
    oracle = set()
    for part in parts:
        if part == "choice":
            oracle.update(name for name, _chain in JOINT_GROUPS)
        elif part.startswith("choice:"):
            oracle.update(part.split(":", 1)[1].split(","))
    xyz = centre_to_fringe(key, smooth_xy, confidence, focal_px, principal_point, lengths, truth,
                           oracle, tracks.fps)
    before = score_3d(xyz, truth)
    xyz, _lengths = refine_clip(xyz, xy, confidence, focal_px, principal_point, lengths,
                                height_m=height, max_evaluations=options.refine_max_evaluations,
                                fps=tracks.fps, knee_hinge=options.refine_knee_hinge)
    after = score_3d(xyz, truth)
    return ((before["mpjpe_mm"], before["pa_mpjpe_mm"]), (after["mpjpe_mm"], after["pa_mpjpe_mm"]))


def main(argv=None):
    parser = argparse.ArgumentParser(prog="benchmarks/oracles_3d.py",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("--clips", default="walk,run-side,wave,cmu-walk")
    parser.add_argument("--clips-folder", default=CLIPS)
    parser.add_argument("--work", help="benchmarks/e2e_jitter.py's folder: our tracks, not gt 2D")
    parser.add_argument("--seeds", type=int, default=6, help="with --work: seeds 0 .. N-1")
    parser.add_argument("--sigma", type=float, default=1.0, help="with --work: marker noise, px")
    args = parser.parse_args(argv)
    cases = [load_case(os.path.join(args.clips_folder, name)) for name in args.clips.split(",")]
    if args.work:
        from benchmarks.e2e_jitter import cached_tracks
        inputs = {case.name: [cached_tracks(case, seed, args.sigma, args.work)
                              for seed in range(args.seeds)] for case in cases}
    else:
        inputs = {case.name: [tracks_from_ground_truth(case)] for case in cases}
    source = f"our tracks, {args.seeds} seeds" if args.work else "gt 2D"
    print(f"truth given ({source}) | "
          + " | ".join(f"{c.name}: before -> after refinement" for c in cases) + " | mean")
    for parts in COMBINATIONS:
        cells, means = [], []
        for case in cases:
            scores = np.mean([np.ravel(solve_with_truth(case, parts, tracks))
                              for tracks in inputs[case.name]], axis=0)
            means.append(scores)
            cells.append("{:.0f}/{:.0f} -> {:.1f}/{:.1f}".format(*scores))
        cells.append("{:.0f}/{:.0f} -> {:.1f}/{:.1f}".format(*np.mean(means, axis=0)))
        print(f"{' + '.join(parts) or 'none'} | " + " | ".join(cells), flush=True)


if __name__ == "__main__":
    main()
