"""The final refinement over the whole clip: one sparse robust least-squares problem.

Unknowns: every joint on every frame (F x 16 x 3, camera space metres) and, optionally, one
log-scale per bone (left and right share theirs). Residuals, each divided by its scale:
- reprojection  sqrt(c) (project(X) - xy) / s               (c: the track's confidence; s the
                points' scale, point_sigma_px: SIGMA_PX, or for tracks that state their
                expected error, Tracks.point_error, that error if larger)
- bone length   (|X_head - X_tail| - L_bone) / SIGMA_LENGTH_M  on every frame, for the 15 bones
                and the key triangle's shoulder-to-shoulder side
- smooth motion (X[t+1] - 2 X[t] + X[t-1]) / (SIGMA_ACCEL_M_PER_S2 dt^2)  every joint and
                coordinate (dt = 1 / fps: an acceleration a moves a joint a dt^2 in a frame)
- lengths       log(L / L_start) / SIGMA_PROPORTION per bone, and the standing height they add up
                to minus the subject's height, / SIGMA_STATURE_M (fixes the scale)
- knee hinge    (optional, ``knee_hinge``) the sine of the shin's angle out of the knee's hinge
                plane / SIGMA_KNEE_HINGE on every frame, each leg (knee_hinge_sine): the knee
                bends about one axis, so a shin seen near its full length may not swing its
                ankle towards or away from the camera out of the plane of the thigh and the body's
                forward, which its track alone (dz = sqrt(L^2 - l^2)) cannot decide
- model depth   (optional, ``cue``) the relative depth of each bone along the ray to the chest,
                d . r / |d|, against the landmark model's (core.skeleton.model_depth), times the square
                root of the model's presence, / cue_sigma, through a Cauchy loss at cue_robust (a
                bone the model got wrong stops pulling): a soft prior, weighed by the 2D it
                refines (cue_prior: loose on exact 2D, at the cue's own error on tracked 2D);
                reprojection and bone lengths stay hard
- joint depth   (optional, ``joint_cue``, tracked 2D only: cue_prior) each joint's depth behind
                the pelvis along the same ray, (X_j - X_pelvis) . r, against the model's in metres
                (core.skeleton.model_depth.joint_depths), times the square root of its presence,
                / JOINT_DEPTH_SIGMA_M, through a Cauchy loss at JOINT_DEPTH_ROBUST
The reprojection residuals go through a Cauchy loss (a track beyond a few ROBUST_SCALE, such as
a joint the tracker lost for some frames, stops pulling) as r -> sign(r) s sqrt(log(1 + (r/s)^2)),
whose square is the Cauchy rho; the other residuals stay quadratic (the bones stay rigid).
scipy.optimize.least_squares (trust region reflective) with the analytic Jacobian as a sparse
matrix (the knee hinge's rows, each from four joints of one frame, by central differences
vectorised over the frames); depths are bounded in front of the camera.
"""

import numpy as np
import scipy.sparse
from scipy.optimize import least_squares

from .bone_lengths import STATURE_REST_FRACTION
from .depth_choice import hinge_sine
from .model_depth import CUE_CHILD, CUE_PARENT, CUE_SMOOTH_S
from .reconstruct import MODEL_DEPTH_SIGMA
from ..body import BONES, JOINT_INDEX, JOINTS

SIGMA_PX = 2.0
SIGMA_LENGTH_M = 0.005
# 3 cm per frame^2 at 30 fps
SIGMA_ACCEL_M_PER_S2 = 27.0
SIGMA_PROPORTION = 0.15
SIGMA_STATURE_M = 0.002
# reprojection residuals (in units of SIGMA_PX) beyond which the Cauchy loss lets go
ROBUST_SCALE = 3.0
MIN_DEPTH_M = 0.1
# inner iterations of the trust-region subproblem (LSMR): the problem is large and stiff, a
# capped inexact step keeps a 300-frame clip within seconds
LSMR_ITERATIONS = 20
# the knee hinge's scale (sine out of the hinge plane, about 17 degrees): the depth choice's hard
# limit (core.skeleton.reconstruct.KNEE_HINGE_TWIST, 30 degrees) made soft; tighter and looser
# scales were no better on the bench (docs/history.md)
SIGMA_KNEE_HINGE = 0.3
# The model depth prior (relative depth, d . r / |d|): its scale, the scale of its Cauchy loss in
# units of that scale, and the cue's smoothing over time (seconds), by the 2D it refines.
# - Exact 2D (tracks that state no point error): looser than the cue's own error, and robust
#   from one scale on. The 2D decides the depths there, and the cue's scatter from frame to frame
#   would go straight into the joints' motion: at 0.2 it doubled the acceleration error of slow
#   motions solved from true 2D.
# - Tracked 2D (tracks that state their point error): the cue's own error
#   (core.skeleton.reconstruct.MODEL_DEPTH_SIGMA: 0.22, robustly, against the true bones of every
#   bench render, from our tracks, however long it is smoothed), robust from 3 of it as the
#   reprojection is. A tracker's joints are a few per cent of the torso off, and the depths the
#   geometry makes of them are no surer than the model's: on the bench's renders from our tracks
#   the solve's joints err by 85 mm along the ray to the body, the model's own by 80 mm. The
#   cue is smoothed over 0.15 s (a symmetric Gaussian: no delay), so its scatter does not jitter
#   the motion; its error is the same at any smoothing, it is held over many frames.
# - The joint depth prior (m), tracked 2D only: the model's depth of each joint behind the
#   pelvis at its own error (against the true joints of the bench's renders from our tracks,
#   about 80 mm on average, the solve's own about 85 mm along the ray), robust from 3 of it.
#   On exact 2D the geometry's depths are much better than the model's (there it cost 3 mm).
SIGMA_MODEL_DEPTH = 0.5
JOINT_DEPTH_SIGMA_M = 0.1
JOINT_DEPTH_ROBUST = 3.0
# (bone prior's scale, its Cauchy scale in units of it, smoothing s, joint prior's scale m or None)
EXACT_2D_CUE = (SIGMA_MODEL_DEPTH, 1.0, CUE_SMOOTH_S, None)
TRACKED_CUE = (MODEL_DEPTH_SIGMA, 3.0, 0.15, JOINT_DEPTH_SIGMA_M)
# step (m) of the knee hinge's central differences
HINGE_STEP_M = 1e-6
# each leg's hinge joints: the hips (the hinge's nominal axis; the leg's own hip is the first
# for the left leg, the second for the right), knee, ankle
HINGE_JOINTS = np.array([[JOINT_INDEX[j] for j in ("hip_l", "hip_r", f"knee_{s}", f"ankle_{s}")]
                         for s in "lr"])

# The rigid links: the 15 bones and the key triangle's shoulder-to-shoulder side.
LINKS = tuple(BONES) + (("shoulder_width", "shoulder_l", "shoulder_r"),)
BONE_HEAD = np.array([JOINT_INDEX[head] for _n, head, _t in LINKS])
BONE_TAIL = np.array([JOINT_INDEX[tail] for _n, _h, tail in LINKS])


def _without_side(name):
    return name[:-2] if name[-2:] in ("_l", "_r") else name


# one length parameter per link, shared by left and right: link -> parameter index
_UNIQUE = list(dict.fromkeys(_without_side(name) for name, _h, _t in LINKS))
BONE_PARAM = np.array([_UNIQUE.index(_without_side(name)) for name, _h, _t in LINKS])
# d stature / d L_bone: 1 for head, neck, spine; 1/2 for each thigh and shin (core.skeleton.reconstruct)
STATURE_WEIGHT = np.array([1.0 if n in ("head", "neck", "spine") else
                           0.5 if n[:-2] in ("thigh", "shin") else 0.0 for n, _h, _t in LINKS])


def knee_hinge_sine(hip_l, hip_r, hip, knee, ankle):
    """Signed sine of the shin's angle out of the knee's hinge plane, joints (..., 3) -> (...,):
    the plane contains the thigh (hip to knee) and is normal to the part of the hip line
    (hip_r to hip_l) across the thigh (depth_choice.hinge_sine, the depth choice's knee limit
    without its absolute value)."""
    return hinge_sine(knee - hip, ankle - knee, hip_l - hip_r)


def _hinge_of_legs(points):
    """knee_hinge_sine of both legs, points (F, 2, 4, 3) at HINGE_JOINTS: (F, 2)."""
    hip_l, hip_r, knee, ankle = np.moveaxis(points, 2, 0)
    own_hip = np.stack([hip_l[:, 0], hip_r[:, 1]], axis=1)
    return knee_hinge_sine(hip_l, hip_r, own_hip, knee, ankle)


def knee_hinge_residuals(xyz):
    """Knee-hinge residuals (F, 2) of joints (F, 16, 3), / SIGMA_KNEE_HINGE, and their derivatives
    (F, 2, 4, 3) with respect to the HINGE_JOINTS (central differences, HINGE_STEP_M)."""
    points = xyz[:, HINGE_JOINTS]
    residual = _hinge_of_legs(points) / SIGMA_KNEE_HINGE
    derivative = np.empty(residual.shape + HINGE_JOINTS.shape[1:] + (3,))
    for a in range(HINGE_JOINTS.shape[1]):
        for c in range(3):
            shift = np.zeros(points.shape)
            shift[:, :, a, c] = HINGE_STEP_M
            derivative[..., a, c] = (_hinge_of_legs(points + shift) - _hinge_of_legs(points - shift)
                                     ) / (2.0 * HINGE_STEP_M * SIGMA_KNEE_HINGE)
    return residual, derivative


def cue_prior(point_error):
    """(scale, Cauchy scale in units of it, smoothing s, joint depth scale m or None: no joint
    prior) of the model depth priors for tracks with ``point_error`` (Tracks.point_error; None:
    exact 2D): EXACT_2D_CUE or TRACKED_CUE."""
    return EXACT_2D_CUE if point_error is None else TRACKED_CUE


def point_sigma_px(xy, point_error):
    """The reprojection's scale (px) for tracks xy (F, 16, 2) px whose points have the expected
    error ``point_error`` (per coordinate, a share of the torso's image length; None: exact):
    SIGMA_PX, or that share of the clip's median neck-to-pelvis length if larger. A tracked
    point several pixels off pulls its joint towards or away from the camera along a bone seen
    near its full length (dz = sqrt(L^2 - l^2)); at the tracker's own error the model's depth
    prior and the bones' rigidity can hold it."""
    if point_error is None:
        return SIGMA_PX
    torso = np.linalg.norm(xy[:, JOINT_INDEX["neck"]] - xy[:, JOINT_INDEX["pelvis"]], axis=-1)
    return max(SIGMA_PX, float(point_error) * float(np.median(torso)))


def cauchy_residual(r, scale):
    """sign(r) scale sqrt(log(1 + (r/scale)^2)) of residuals r (N,), and its derivative (N,)."""
    u = r / scale
    log_term = np.log1p(u * u)
    root = np.sqrt(log_term)
    # d/dr = |u| / ((1 + u^2) sqrt(log(1 + u^2))), which tends to 1 at r = 0
    small = root < 1e-8
    slope = np.where(small, 1.0, np.abs(u) / ((1.0 + u * u) * np.where(small, 1.0, root)))
    return np.sign(r) * scale * root, slope


class ClipProblem:
    """Residuals and their sparse Jacobian for F frames; see the module docstring.
    robust_reprojection: the Cauchy transform of the reprojection residuals (else plain);
    fps: the clip's frame rate (frames per second); knee_hinge: with the knee-hinge residuals;
    sigma_px: the reprojection's scale (px, point_sigma_px);
    cue: None or (depth (F, 16) the model's relative depth of the bone ending in each joint,
    already turned to the solved torso (core.skeleton.model_depth.frame_reflection), NaN: none; weight
    (F,); ray (F, 3) unit, the ray to the chest) for the model depth prior; cue_sigma, cue_robust:
    that prior's scale and its Cauchy loss's scale in units of it (cue_prior); joint_cue: None
    or (behind (F, 16) m, the model's depth of each joint behind the pelvis, already turned to
    the solved torso, NaN: none; scale m, JOINT_DEPTH_SIGMA_M) for the joint depth prior, with
    the cue's weight and ray (it needs ``cue``)."""

    def __init__(self, xy, confidence, focal_px, principal_point, start_lengths, height_m,
                 free_lengths, robust_reprojection=True, fps=30.0, knee_hinge=False, cue=None,
                 sigma_px=SIGMA_PX, cue_sigma=SIGMA_MODEL_DEPTH, cue_robust=1.0, joint_cue=None):
        self.robust_reprojection = robust_reprojection
        self.knee_hinge = knee_hinge
        self.cue = None
        self.joint_cue = None
        if cue is not None:
            depth, weight, ray = cue
            c = depth[:, CUE_CHILD]
            presence = np.sqrt(np.clip(weight, 0.0, 1.0))[:, None]
            # a bone without a cue keeps a zero-weight row (the structure stays one shape)
            scale = np.where(np.isfinite(c), presence, 0.0)
            self.cue = (np.nan_to_num(c), scale / cue_sigma, np.asarray(ray))
            if joint_cue is not None:
                behind, joint_sigma_m = joint_cue
                joint_scale = np.where(np.isfinite(behind), presence, 0.0)
                # the pelvis is the origin: its row stays, at zero weight
                joint_scale[:, JOINT_INDEX["pelvis"]] = 0.0
                self.joint_cue = (np.nan_to_num(behind), joint_scale / joint_sigma_m,
                                  np.asarray(ray))
        self.cue_robust = cue_robust
        self.accel_sigma_m = SIGMA_ACCEL_M_PER_S2 / fps ** 2
        self.frames = len(xy)
        self.xy = xy
        self.weight = np.sqrt(np.clip(confidence, 0.0, 1.0)) / sigma_px
        self.focal = focal_px
        self.principal_point = np.asarray(principal_point, dtype=np.float64)
        self.start = np.array([start_lengths[n] for n, _h, _t in LINKS])
        self.height = height_m
        self.free_lengths = free_lengths
        self.n_points = self.frames * len(JOINTS) * 3
        self.n_params = self.n_points + (len(_UNIQUE) if free_lengths else 0)
        self._build_structure()

    def point_index(self, t, j, c):
        return (t * len(JOINTS) + j) * 3 + c

    def _build_structure(self):
        f, j_count = self.frames, len(JOINTS)
        t = np.arange(f)
        rows, cols = [], []
        # reprojection: row (t, j, k) depends on x, y, z of (t, j)
        tj = np.stack(np.meshgrid(t, np.arange(j_count), indexing="ij"), -1).reshape(-1, 2)
        base = 2 * (tj[:, 0] * j_count + tj[:, 1])
        self.n_reproj = 2 * f * j_count
        for k in range(2):
            for c in range(3):
                rows.append(base + k)
                cols.append(self.point_index(tj[:, 0], tj[:, 1], c))
        # bone length: row (t, b) depends on both joints' xyz (and the bone's length parameter)
        b_count = len(LINKS)
        tb = np.stack(np.meshgrid(t, np.arange(b_count), indexing="ij"), -1).reshape(-1, 2)
        bone_rows = self.n_reproj + tb[:, 0] * b_count + tb[:, 1]
        for joints in (BONE_HEAD, BONE_TAIL):
            for c in range(3):
                rows.append(bone_rows)
                cols.append(self.point_index(tb[:, 0], joints[tb[:, 1]], c))
        if self.free_lengths:
            rows.append(bone_rows)
            cols.append(self.n_points + BONE_PARAM[tb[:, 1]])
        self.tb = tb
        self.n_bone = f * b_count
        # acceleration: row (t, j, c), t = 1 .. F-2, depends on (t-1, t, t+1) of (j, c)
        start = self.n_reproj + self.n_bone
        inner = np.arange(1, f - 1)
        tjc = np.stack(np.meshgrid(inner, np.arange(j_count), np.arange(3), indexing="ij"),
                       -1).reshape(-1, 3)
        self.n_accel = len(tjc)
        accel_rows = start + np.arange(self.n_accel)
        for shift in (-1, 0, 1):
            rows.append(accel_rows)
            cols.append(self.point_index(tjc[:, 0] + shift, tjc[:, 1], tjc[:, 2]))
        start += self.n_accel
        self.n_hinge = 0
        if self.knee_hinge:
            # row (t, leg) depends on the xyz of the leg's four HINGE_JOINTS on frame t
            tla = np.stack(np.meshgrid(t, np.arange(2), np.arange(4), np.arange(3),
                                       indexing="ij"), -1).reshape(-1, 4)
            rows.append(start + 2 * tla[:, 0] + tla[:, 1])
            cols.append(self.point_index(tla[:, 0], HINGE_JOINTS[tla[:, 1], tla[:, 2]],
                                         tla[:, 3]))
            self.n_hinge = 2 * f
            start += self.n_hinge
        self.n_cue = 0
        if self.cue is not None:
            # row (t, b) depends on the xyz of the bone's child and parent on frame t
            n_b = len(CUE_CHILD)
            tb_cue = np.stack(np.meshgrid(t, np.arange(n_b), indexing="ij"), -1).reshape(-1, 2)
            cue_rows = start + tb_cue[:, 0] * n_b + tb_cue[:, 1]
            for joints in (CUE_CHILD, CUE_PARENT):
                for c in range(3):
                    rows.append(cue_rows)
                    cols.append(self.point_index(tb_cue[:, 0], joints[tb_cue[:, 1]], c))
            self.n_cue = f * n_b
            start += self.n_cue
        if self.joint_cue is not None:
            # row (t, j) depends on the xyz of joint j and of the pelvis on frame t
            tj = np.stack(np.meshgrid(t, np.arange(j_count), indexing="ij"), -1).reshape(-1, 2)
            joint_rows = start + tj[:, 0] * j_count + tj[:, 1]
            for joints in (tj[:, 1], np.full(len(tj), JOINT_INDEX["pelvis"])):
                for c in range(3):
                    rows.append(joint_rows)
                    cols.append(self.point_index(tj[:, 0], joints, c))
            start += f * j_count
        self.n_rows = start
        if self.free_lengths:
            u = len(_UNIQUE)
            rows.append(start + np.arange(u))
            cols.append(self.n_points + np.arange(u))
            rows.append(np.full(u, start + u))
            cols.append(self.n_points + np.arange(u))
            self.n_rows = start + u + 1
        self.rows = np.concatenate(rows)
        self.cols = np.concatenate(cols)

    def unpack(self, params):
        xyz = params[:self.n_points].reshape(self.frames, len(JOINTS), 3)
        if self.free_lengths:
            lengths = self.start * np.exp(params[self.n_points:][BONE_PARAM])
        else:
            lengths = self.start
        return xyz, lengths

    def _reprojection(self, xyz):
        """Weighted reprojection residuals (F, 16, 2), in units of the points' scale."""
        # u = f X / Z + c
        return (self.focal * xyz[..., :2] / xyz[..., 2:3] + self.principal_point - self.xy) \
            * self.weight[..., None]

    def _cue_terms(self, xyz):
        """The model depth prior: Cauchy residuals (F, B) and their derivatives (F, B, 3) with
        respect to the bone's child (the parent's are their negatives)."""
        target, scale, ray = self.cue
        bone = xyz[:, CUE_CHILD] - xyz[:, CUE_PARENT]
        norm = np.maximum(np.linalg.norm(bone, axis=2), 1e-9)
        g = np.einsum("fbi,fi->fb", bone, ray) / norm
        raw = (g - target) * scale
        value, slope = cauchy_residual(raw.ravel(), self.cue_robust)
        # d g / d bone = r / |d| - g d / |d|^2
        dg = ray[:, None, :] / norm[..., None] - (g / norm ** 2)[..., None] * bone
        derivative = (slope.reshape(raw.shape) * scale)[..., None] * dg
        return value.reshape(raw.shape), derivative

    def _joint_terms(self, xyz):
        """The joint depth prior: Cauchy residuals (F, 16) and their derivatives (F, 16, 3) with
        respect to the joint (the pelvis's are their negatives)."""
        target, scale, ray = self.joint_cue
        # (X_j - X_pelvis) . r, linear in both joints
        behind = np.einsum("fji,fi->fj", xyz - xyz[:, JOINT_INDEX["pelvis"], None], ray)
        value, slope = cauchy_residual(((behind - target) * scale).ravel(), JOINT_DEPTH_ROBUST)
        derivative = (slope.reshape(scale.shape) * scale)[..., None] * ray[:, None, :]
        return value.reshape(scale.shape), derivative

    def residuals(self, params):
        xyz, lengths = self.unpack(params)
        reproj = self._reprojection(xyz)
        if self.robust_reprojection:
            reproj = cauchy_residual(reproj, ROBUST_SCALE)[0]
        vec = xyz[:, BONE_HEAD] - xyz[:, BONE_TAIL]
        bone = (np.linalg.norm(vec, axis=2) - lengths) / SIGMA_LENGTH_M
        # second differences X[t+1] - 2 X[t] + X[t-1]
        accel = (xyz[2:] - 2.0 * xyz[1:-1] + xyz[:-2]) / self.accel_sigma_m
        parts = [reproj.ravel(), bone.ravel(), accel.ravel()]
        if self.knee_hinge:
            parts.append(knee_hinge_residuals(xyz)[0].ravel())
        if self.cue is not None:
            parts.append(self._cue_terms(xyz)[0].ravel())
        if self.joint_cue is not None:
            parts.append(self._joint_terms(xyz)[0].ravel())
        if self.free_lengths:
            log_scale = params[self.n_points:]
            stature = (STATURE_WEIGHT * lengths).sum() + STATURE_REST_FRACTION * self.height
            parts += [log_scale / SIGMA_PROPORTION,
                      np.array([(stature - self.height) / SIGMA_STATURE_M])]
        return np.concatenate(parts)

    def jacobian(self, params):
        xyz, lengths = self.unpack(params)
        x, y, z = xyz[..., 0].ravel(), xyz[..., 1].ravel(), xyz[..., 2].ravel()
        w = self.weight.ravel()
        f = self.focal
        zero = np.zeros_like(x)
        # d(f X / Z)/dX = f / Z, d/dZ = -f X / Z^2 (same for Y); order: k, then c
        # the Cauchy transform's slope per reprojection residual (u, v of each joint and frame)
        slope_u = slope_v = 1.0
        if self.robust_reprojection:
            reproj = self._reprojection(xyz)
            slope_u = cauchy_residual(reproj[..., 0].ravel(), ROBUST_SCALE)[1]
            slope_v = cauchy_residual(reproj[..., 1].ravel(), ROBUST_SCALE)[1]
        values = [slope_u * w * f / z, zero, -slope_u * w * f * x / z ** 2,
                  zero, slope_v * w * f / z, -slope_v * w * f * y / z ** 2]
        vec = xyz[:, BONE_HEAD] - xyz[:, BONE_TAIL]
        unit = vec / np.maximum(np.linalg.norm(vec, axis=2, keepdims=True), 1e-12)
        unit = unit.reshape(-1, 3) / SIGMA_LENGTH_M
        values += [unit[:, 0], unit[:, 1], unit[:, 2], -unit[:, 0], -unit[:, 1], -unit[:, 2]]
        if self.free_lengths:
            values.append(-lengths[self.tb[:, 1]] / SIGMA_LENGTH_M)
        ones = np.full(self.n_accel, 1.0 / self.accel_sigma_m)
        values += [ones, -2.0 * ones, ones]
        if self.knee_hinge:
            values.append(knee_hinge_residuals(xyz)[1].ravel())
        # the two priors' rows: d/d(first joint) = derivative, d/d(second joint) = -derivative
        for present, terms in ((self.cue is not None, self._cue_terms),
                               (self.joint_cue is not None, self._joint_terms)):
            if present:
                derivative = terms(xyz)[1].reshape(-1, 3)
                values += [derivative[:, 0], derivative[:, 1], derivative[:, 2],
                           -derivative[:, 0], -derivative[:, 1], -derivative[:, 2]]
        if self.free_lengths:
            values.append(np.full(len(_UNIQUE), 1.0 / SIGMA_PROPORTION))
            # d stature / d log_scale_u = sum over bones of u of weight * length
            per_param = np.bincount(BONE_PARAM, weights=STATURE_WEIGHT * lengths,
                                    minlength=len(_UNIQUE))
            values.append(per_param / SIGMA_STATURE_M)
        return scipy.sparse.csr_matrix((np.concatenate(values), (self.rows, self.cols)),
                                       shape=(self.n_rows, self.n_params))


def refine_clip(xyz, xy, confidence, focal_px, principal_point, lengths, *, height_m,
                free_lengths=True, max_evaluations=30, loss="cauchy reprojection", fps=30.0,
                knee_hinge=False, cue=None, sigma_px=SIGMA_PX, cue_sigma=SIGMA_MODEL_DEPTH,
                cue_robust=1.0, joint_cue=None, progress=None):
    """Refine joints (F, 16, 3) m against tracks xy (F, 16, 2) px with confidence (F, 16), at
    ``fps`` frames per second; ``knee_hinge``: with the knee-hinge residuals (SolveOptions.
    refine_knee_hinge); cue: None or the model depth prior's (depth, weight, ray) (ClipProblem),
    cue_sigma, cue_robust its scales (cue_prior); joint_cue: None or the joint depth prior's
    (behind, scale) (ClipProblem; with ``cue``); sigma_px: the reprojection's scale, px
    (point_sigma_px).

    lengths: {bone: m}, the starting bone lengths; loss: "cauchy reprojection" (the module
    docstring's), or a scipy.optimize.least_squares loss on every residual ("soft_l1", at
    ROBUST_SCALE, for core.skeleton.focal_estimate); progress: callable(done, total) before every
    evaluation of the residuals and of the Jacobian (done: residual evaluations so far, total:
    max_evaluations); an exception it raises stops the refinement and propagates.
    Returns (xyz (F, 16, 3), {bone: m}).
    """
    robust = loss == "cauchy reprojection"
    problem = ClipProblem(xy, confidence, focal_px, principal_point, lengths, height_m,
                          free_lengths, robust_reprojection=robust, fps=fps,
                          knee_hinge=knee_hinge, cue=cue, sigma_px=sigma_px,
                          cue_sigma=cue_sigma, cue_robust=cue_robust, joint_cue=joint_cue)
    start = np.concatenate([xyz.ravel(), np.zeros(problem.n_params - problem.n_points)])
    lower = np.full(problem.n_params, -np.inf)
    lower[2:problem.n_points:3] = MIN_DEPTH_M
    start[2:problem.n_points:3] = np.maximum(start[2:problem.n_points:3], 1.01 * MIN_DEPTH_M)
    residuals, jacobian = problem.residuals, problem.jacobian
    if progress is not None:
        evaluations = [0]

        def residuals(params):
            progress(min(evaluations[0], max_evaluations), max_evaluations)
            evaluations[0] += 1
            return problem.residuals(params)

        def jacobian(params):
            progress(min(evaluations[0], max_evaluations), max_evaluations)
            return problem.jacobian(params)

    result = least_squares(residuals, start, jac=jacobian,
                           bounds=(lower, np.full(problem.n_params, np.inf)),
                           loss="linear" if robust else loss, f_scale=ROBUST_SCALE, method="trf",
                           tr_solver="lsmr", tr_options={"maxiter": LSMR_ITERATIONS},
                           x_scale="jac", max_nfev=max_evaluations)
    refined, refined_lengths = problem.unpack(result.x)
    return refined.copy(), {name: float(v) for (name, _h, _t), v in zip(LINKS, refined_lengths)}
