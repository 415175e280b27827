"""The 3D solve under perspective, tracks -> skeleton (paper section 4): every step in order.

    solve(tracks, *, camera=None, height_m=1.75, options=None, progress=None) -> Skeleton3D

Steps (each addition to the paper can be switched off in
``core.skeleton.reconstruct.SolveOptions`` to measure it):
0. (addition) torso points the tracker lost predicted from their neighbours (core.skeleton.torso_repair);
1. the focal length: given (CameraSpec) or estimated from the clip (core.skeleton.focal_estimate);
2. bone lengths: the subject's height times core.body's proportions, then (addition)
   re-proportioned from the clip: a bone never projects longer than its length allows
   (core.skeleton.bone_lengths);
3. the key triangle (eqs 6-11) and every other joint centre to fringe, the near/far choice of
   each bone decided over the whole clip (core.skeleton.reconstruct.reconstruct_joints);
4. (addition) a least-squares refinement over the clip (core.skeleton.refine), its reprojection
   at the tracks' own point error where they state one (Tracks.point_error), with (addition) a soft
   knee hinge and, where the tracks carry the landmark model's 3D, its bones' relative depths
   and (tracked 2D) its joints' depths behind the pelvis as soft priors;
5. the world frame: Z up, the floor under the feet (core.skeleton.world_frame).
Output: Skeleton3D, camera space (x right, y down, z forward), metres; extra carries
"world", "bone_lengths" and "focal" (how the focal length was obtained).
"""

import numpy as np

from . import model_depth
from .bone_lengths import clip_bone_lengths, length_jitter_px, table_lengths
from .calibrate import check_key_triangle
from .camera import CameraSpec
from .focal_estimate import estimate_focal
from .key_triangle import KEY_INDEX
from .reconstruct import SolveOptions, check_in_front, presmooth_tracks, reconstruct_joints
from .refine import cue_prior, point_sigma_px, refine_clip
from .torso_repair import repair_torso
from .world_frame import world_frame
from ..body import BONES, JOINT_INDEX, JOINTS, KEY_TRIANGLE, check_height
from ..errors import VidmocapError
from ..io.formats import Skeleton3D


def check_tracks(tracks):
    """Raise VidmocapError for tracks that cannot be reconstructed (NaNs, < 2 frames, no size)."""
    xy = np.asarray(tracks.xy, dtype=np.float64)
    if xy.ndim != 3 or xy.shape[1:] != (len(JOINTS), 2):
        raise VidmocapError(f"tracks: expected (frames, {len(JOINTS)}, 2) points, got {xy.shape}")
    if xy.shape[0] < 2:
        raise VidmocapError(f"tracks: {xy.shape[0]} frame(s); the reconstruction needs at least "
                            "two")
    bad = ~np.isfinite(xy).all(axis=2)
    if bad.any():
        t, j = np.argwhere(bad)[0]
        raise VidmocapError(f"tracks: joint {JOINTS[j]!r} on frame {int(tracks.frames[t])} is "
                            "not a number (NaN); track or key it before solving")
    conf = np.asarray(tracks.confidence, dtype=np.float64)
    if conf.shape != xy.shape[:2] or not np.isfinite(conf).all():
        raise VidmocapError("tracks: confidences must be finite, one per joint and frame")
    w, h = tracks.image_size
    if w <= 0 or h <= 0:
        raise VidmocapError("tracks: no image_size; the principal point needs it")


# Each step's share of the solve's progress, about its share of the time on a 300-frame clip
# (the focal search and the refinement dominate).
STEP_SHARE = {"focal": 35.0, "lengths": 5.0, "centre to fringe": 10.0, "refine": 37.0}


class _SolveProgress:
    """``progress(done, total=100, message)`` of the solve from its steps' own progress: step
    ``message`` at ``done / total`` of its own work is at start + share * done / total percent
    of the whole (shares: {message: weight}, in order)."""

    def __init__(self, progress, shares):
        self.progress = progress
        whole = sum(shares.values())
        self.span = {}
        start = 0.0
        for message, weight in shares.items():
            self.span[message] = (start, 100.0 * weight / whole)
            start += 100.0 * weight / whole

    def __call__(self, message, done=0, total=1):
        if self.progress is not None:
            start, share = self.span[message]
            self.progress(min(int(start + share * done / max(total, 1)), 99), 100, message)

    def done(self):
        if self.progress is not None:
            self.progress(100, 100, "done")


def solve(tracks, *, camera=None, height_m=1.75, options=None, progress=None):
    """Reconstruct the 3D skeleton of a clip from its 2D tracks.

    tracks: core.io.formats.Tracks (F >= 2 frames, no NaNs); camera: CameraSpec or None (focal
    estimated); height_m: the subject's standing height, metres; options: SolveOptions;
    progress: callable(done, total, message), done in percent of the solve (total 100),
    called often (every candidate of the focal search, every evaluation of the refinement);
    an exception it raises stops the solve and propagates (how a caller interrupts it).
    Returns Skeleton3D with xyz (F, 16, 3) camera space metres and extra {"world",
    "bone_lengths", "focal"}. Raises VidmocapError for degenerate input (NaNs, < 2 frames, a
    collinear or zero-size key triangle, joints behind the camera, a height outside
    core.body.HEIGHT_RANGE_M).
    """
    options = options or SolveOptions()
    camera = camera or CameraSpec()
    check_tracks(tracks)
    check_height(height_m)
    focal_px = camera.focal_in_pixels(tracks.image_size)
    report = _SolveProgress(progress, {"estimating the focal length": STEP_SHARE["focal"]
                                       if focal_px is None else 0.0,
                                       "bone lengths": STEP_SHARE["lengths"],
                                       "centre to fringe": STEP_SHARE["centre to fringe"],
                                       "refining over the clip": STEP_SHARE["refine"]
                                       if options.refine else 0.0})
    xy = np.asarray(tracks.xy, dtype=np.float64)
    check_key_triangle(xy[0, KEY_INDEX], int(tracks.frames[0]))
    confidence = np.clip(np.asarray(tracks.confidence, dtype=np.float64), 0.0, 1.0)
    if options.torso_repair:
        xy = repair_torso(xy, confidence)
    principal_point = camera.principal_point_px(tracks.image_size)
    focal_info = {"focal_px": focal_px, "source": "given"}
    if focal_px is None:
        step = "estimating the focal length"
        report(step)
        focal_px, focal_info = estimate_focal(
            xy, confidence, principal_point, tracks.image_size, height_m=height_m,
            options=options, fps=tracks.fps, frame_numbers=tracks.frames,
            progress=lambda done, total: report(step, done, total))
    report("bone lengths")
    # the first estimate works on lightly smoothed tracks (the refinement fits the raw ones)
    smooth_xy = presmooth_tracks(xy, confidence, options.track_sigma_s * tracks.fps)
    table = table_lengths(height_m)
    cue = model_depth.cue_from_tracks(tracks) if options.model_depth else None
    lengths = (clip_bone_lengths(smooth_xy, confidence, focal_px, principal_point, table,
                                 height_m, options=options,
                                 noise_px=length_jitter_px(xy, leg_cap=options.leg_jitter_cap),
                                 fps=tracks.fps,
                                 spine_depth=None if cue is None
                                 else cue.depth[:, JOINT_INDEX["pelvis"]])
               if options.clip_lengths else table)
    report("centre to fringe")
    xyz = reconstruct_joints(smooth_xy, confidence, focal_px, principal_point, lengths,
                             options=options, frame_numbers=tracks.frames, fps=tracks.fps,
                             cue=cue)
    check_in_front(xyz, tracks.frames)
    if options.refine:
        step = "refining over the clip"
        report(step)
        refine_cue = joint_cue = None
        cue_sigma, cue_robust, cue_smooth_s, joint_sigma_m = cue_prior(tracks.point_error)
        if cue is not None and options.refine_model_depth:
            key = xyz[:, [JOINT_INDEX[j] for j in KEY_TRIANGLE]]
            reflection = model_depth.frame_reflection(cue.torso, key)[:, None]
            depth = model_depth.smoothed_depths(tracks, cue_smooth_s)
            refine_cue = (depth * reflection, cue.weight,
                          key[:, 2] / np.linalg.norm(key[:, 2], axis=1, keepdims=True))
            if joint_sigma_m is not None:
                body_m = sum(lengths[name] for name, _h, _t in BONES)
                joint_cue = (model_depth.joint_depths(tracks, cue_smooth_s, body_m) * reflection,
                             joint_sigma_m)
        xyz, lengths = refine_clip(xyz, xy, confidence, focal_px, principal_point, lengths,
                                   height_m=height_m, free_lengths=options.refine_lengths,
                                   max_evaluations=options.refine_max_evaluations,
                                   fps=tracks.fps, knee_hinge=options.refine_knee_hinge,
                                   cue=refine_cue, cue_sigma=cue_sigma, cue_robust=cue_robust,
                                   joint_cue=joint_cue,
                                   sigma_px=point_sigma_px(xy, tracks.point_error),
                                   progress=lambda done, total: report(step, done, total))
        check_in_front(xyz, tracks.frames)
    extra = {"world": world_frame(xyz, height_m=height_m),
             "bone_lengths": {name: round(float(lengths[name]), 5) for name, _h, _t in BONES},
             "shoulder_width_m": round(float(lengths["shoulder_width"]), 5),
             "focal": focal_info}
    report.done()
    return Skeleton3D(frames=np.asarray(tracks.frames, dtype=np.int64), xyz=xyz,
                      focal_px=float(focal_px), principal_point=principal_point, extra=extra)
