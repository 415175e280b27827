"""The torso's pose on every frame from all its points (addition; SolveOptions.torso_pose).

    torso_model(lengths) -> (7, 3) m, TORSO_POINTS in the body frame
    fit_torso_poses(xy, confidence, scale, model, focal_px, principal_point, rotations,
                    translations) -> refined poses and their robust costs
    choose_torso_poses(xy, confidence, focal_px, principal_point, lengths, fps) -> the body's
        (left, up, forwards) (F, 3, 3) and the chest's depth (F,) m on every frame, from the
        torso's chosen poses

The paper's key triangle (shoulders, chest; core.skeleton.key_triangle) is a three-point pose: a few
pixels on one shoulder of a 20-50 px triangle turn it by tens of degrees (docs/history.md).
Here a rigid torso of seven points (shoulders, chest, neck, pelvis, hips) is fitted to
each frame by its reprojection error, each point weighted by its track confidence and by a
Cauchy weight at CAUCHY_SHARE of the image torso, so that one point off its place stops
pulling. The torso is near planar (the body frame's X-Z plane), so a frame has two poses that
fit (the planar ambiguity: the torso tilted towards or away from the camera); each frame's
candidates are the planar solutions (OpenCV's IPPE) of all points and of every set without one
of them, refined and merged, and the clip chooses between them as core.skeleton.key_triangle chooses the
triangle's poses (upright body, the limbs' 2D bends, smooth turns, Viterbi), with their robust
reprojection cost added; the chosen turns are smoothed over frames. The result regularises
the key triangle's own choice (core.skeleton.key_triangle.choose_key_triangles, ``torso_axes``): the
triangle keeps its exact three-point turns, the torso says which of them turns the body the
right way; and the torso's depth is the triangle's (``chest_depth``): seven points spanning
the trunk place it far more steadily than three a shoulder line apart (a pixel of slow drift
on a 20 px triangle moves it by a tenth of its depth).

Body frame as core.skeleton.calibrate: metres, X to the person's left, Z up, the person faces -Y, the
chest at the origin; camera space x right, y down, z forward; a pose maps body to camera,
x = R X + t.
"""


import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from .calibrate import key_triangle_model
from .camera import intrinsic_matrix
from ..errors import VidmocapError
from .key_triangle import choose_body_turn, smooth_turns
from ..body import JOINT_INDEX, REST_POSE_UNIT

# the torso's points; the first three are the key triangle's rows (core.body.KEY_TRIANGLE)
TORSO_POINTS = ("shoulder_l", "shoulder_r", "chest", "neck", "pelvis", "hip_l", "hip_r")
TORSO_INDEX = [JOINT_INDEX[name] for name in TORSO_POINTS]
# a point's Cauchy scale: this share of the torso's image size (shoulder line or spine, the
# longer); a point off by it weighs half
CAUCHY_SHARE = 0.1
# the hip joints below the pelvis joint over their half spacing (core.body.REST_POSE_UNIT)
HIP_DROP_RATIO = ((REST_POSE_UNIT["pelvis"][2] - REST_POSE_UNIT["hip_l"][2])
                  / REST_POSE_UNIT["hip_l"][0])
# Gauss-Newton iterations of the per-frame fit, and the candidates kept per frame: poses
# closer than MERGE_ANGLE_RAD in rotation are one
FIT_ITERATIONS = 12
MAX_CANDIDATES = 4
MERGE_ANGLE_RAD = np.radians(10.0)
# the reprojection cost's weight in the clip-wide choice (per unit of Cauchy cost)
REPROJECTION_WEIGHT = 1.0


def torso_model(lengths):
    """The rigid torso in the body frame: (7, 3) float64 m, rows as TORSO_POINTS.

    lengths {bone or "shoulder_width": m}: the key triangle from the clavicles and the shoulder
    width (key_triangle_model), the neck straight above the chest, the pelvis the spine below
    it, the hips each the hip bone from the pelvis, apart along X and HIP_DROP_RATIO of their
    half spacing below the pelvis.
    """
    key = key_triangle_model(lengths["clavicle_l"], lengths["clavicle_r"],
                             lengths["shoulder_width"])
    pelvis = np.array([0.0, 0.0, -lengths["spine"]])
    hips = []
    for side, sign in (("l", 1.0), ("r", -1.0)):
        half = lengths[f"hip_{side}"] / np.hypot(1.0, HIP_DROP_RATIO)
        hips.append(pelvis + [sign * half, 0.0, -HIP_DROP_RATIO * half])
    return np.vstack([key, [[0.0, 0.0, lengths["neck"]]], pelvis, hips])


def _skew(v):
    """Cross-product matrices (..., 3, 3) of vectors (..., 3)."""
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2] = -v[..., 2], v[..., 1]
    out[..., 1, 0], out[..., 1, 2] = v[..., 2], -v[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -v[..., 1], v[..., 0]
    return out


def _solve_spd(matrices, vectors):
    """x with A x = b for symmetric positive definite A (N, K, K) and b (N, K): (N, K).

    Cholesky, A = L L^T, then the two triangular solves, written in numpy over the batch:
    LAPACK's batched solve through OpenBLAS changes its last bits with BLAS's thread count,
    and the batch's workers (one BLAS thread each) must give the serial run's bytes."""
    n, k = vectors.shape
    lower = np.zeros_like(matrices)
    for j in range(k):
        # L_jj = sqrt(A_jj - sum_m L_jm^2); L_ij = (A_ij - sum_m L_im L_jm) / L_jj, i > j
        pivot = np.sqrt(np.maximum(matrices[:, j, j] - (lower[:, j, :j] ** 2).sum(axis=1),
                                   1e-300))
        lower[:, j, j] = pivot
        below = matrices[:, j + 1:, j] - (lower[:, j + 1:, :j] * lower[:, None, j, :j]).sum(axis=2)
        lower[:, j + 1:, j] = below / pivot[:, None]
    # L y = b, then L^T x = y
    y = np.zeros((n, k))
    for i in range(k):
        y[:, i] = (vectors[:, i] - (lower[:, i, :i] * y[:, :i]).sum(axis=1)) / lower[:, i, i]
    x = np.zeros((n, k))
    for i in reversed(range(k)):
        x[:, i] = (y[:, i] - (lower[:, i + 1:, i] * x[:, i + 1:]).sum(axis=1)) / lower[:, i, i]
    return x


def _residuals(rotations, translations, model, xy, focal_px, principal_point):
    """Camera points (N, P, 3) and reprojection residuals (N, P, 2) px of N poses."""
    points = np.einsum("nij,pj->npi", rotations, model) + translations[:, None, :]
    depth = np.maximum(points[..., 2:3], 1e-3)
    return points, focal_px * points[..., :2] / depth + principal_point - xy


def _robust_cost(residuals, confidence, scale):
    """Per-pose Cauchy cost (N,): sum over points of confidence x log(1 + (r / scale)^2)."""
    squared = (residuals ** 2).sum(axis=-1) / scale[:, None] ** 2
    return (confidence * np.log1p(squared)).sum(axis=-1)


def fit_torso_poses(xy, confidence, scale, model, focal_px, principal_point, rotations,
                    translations):
    """Damped Gauss-Newton on the robust reprojection cost of N torso poses at once.

    xy (N, P, 2) px, confidence (N, P) in [0, 1], scale (N,) px (the Cauchy scale), model
    (P, 3) m, rotations (N, 3, 3) and translations (N, 3) m the starts. Each step is an
    iteratively reweighted least-squares step (weights confidence / (1 + (r / scale)^2));
    a step that raises a pose's cost is refused and its damping raised.
    Returns (rotations (N, 3, 3), translations (N, 3), costs (N,) as _robust_cost).
    """
    rotations, translations = rotations.copy(), translations.copy()
    points, residual = _residuals(rotations, translations, model, xy, focal_px, principal_point)
    cost = _robust_cost(residual, confidence, scale)
    damping = np.full(len(xy), 1e-3)
    for _ in range(FIT_ITERATIONS):
        weight = confidence / (1.0 + (residual ** 2).sum(axis=-1) / scale[:, None] ** 2)
        depth = np.maximum(points[..., 2], 1e-3)
        # d(u, v)/d(camera point): f / z [[1, 0, -x/z], [0, 1, -y/z]]
        projection = np.zeros(points.shape[:2] + (2, 3))
        projection[..., 0, 0] = projection[..., 1, 1] = focal_px / depth
        projection[..., :, 2] = -focal_px * points[..., :2] / depth[..., None] ** 2
        # d(camera point)/d(turn w, shift t): R exp([w]) X -> -[R X]_x w, and the identity
        offsets = points - translations[:, None, :]
        # einsum, not matmul: BLAS's kernels change with its thread count, and so did the
        # poses' last bits (the batch's workers run BLAS on one thread)
        jacobian = np.concatenate([np.einsum("npij,npjk->npik", projection, -_skew(offsets)),
                                   projection], axis=-1)  # (N, P, 2, 6)
        normal = np.einsum("np,npki,npkj->nij", weight, jacobian, jacobian)
        gradient = np.einsum("np,npki,npk->ni", weight, jacobian, residual)
        diagonal = np.einsum("nii->ni", normal) + 1e-9
        step = -_solve_spd(normal + damping[:, None, None] * np.eye(6) * diagonal[:, None],
                           gradient)
        trial_rotations = np.einsum("nij,njk->nik", Rotation.from_rotvec(step[:, :3]).as_matrix(),
                                    rotations)
        trial_translations = translations + step[:, 3:]
        trial_points, trial_residual = _residuals(trial_rotations, trial_translations, model, xy,
                                                  focal_px, principal_point)
        trial_cost = _robust_cost(trial_residual, confidence, scale)
        better = (trial_cost <= cost) & (trial_points[..., 2].min(axis=1) > 1e-2)
        rotations[better], translations[better] = trial_rotations[better], \
            trial_translations[better]
        points[better], residual[better] = trial_points[better], trial_residual[better]
        cost[better] = trial_cost[better]
        damping = np.where(better, np.maximum(damping / 10.0, 1e-9), damping * 10.0)
    return rotations, translations, cost


def planar_starts(xy_torso, model, focal_px, principal_point):
    """Start poses of one frame (list of (R (3, 3), t (3,))): the planar PnP solutions (IPPE,
    both of the planar ambiguity) of all torso points and of every set without one point."""
    camera = intrinsic_matrix(focal_px, principal_point)
    count = len(model)
    subsets = [np.arange(count)] + [np.delete(np.arange(count), k) for k in range(count)]
    starts = []
    for subset in subsets:
        found, rvecs, tvecs, _errors = cv2.solvePnPGeneric(
            model[subset], xy_torso[subset].astype(np.float64), camera, None,
            flags=cv2.SOLVEPNP_IPPE)
        for rvec, tvec in zip(rvecs[:found], tvecs[:found]):
            if tvec.ravel()[2] > 0:
                starts.append((cv2.Rodrigues(rvec)[0], tvec.ravel()))
    return starts


def torso_scale_px(xy):
    """Each frame's Cauchy scale (F,) px: CAUCHY_SHARE of the longer of its image shoulder line
    and spine (chest to pelvis); xy (F, 16, 2) px."""
    shoulders = np.linalg.norm(xy[:, JOINT_INDEX["shoulder_l"]] - xy[:, JOINT_INDEX["shoulder_r"]],
                               axis=1)
    spine = np.linalg.norm(xy[:, JOINT_INDEX["chest"]] - xy[:, JOINT_INDEX["pelvis"]], axis=1)
    return CAUCHY_SHARE * np.maximum(np.maximum(shoulders, spine), 1.0)


def frame_candidates(xy, confidence, model, focal_px, principal_point):
    """Every frame's distinct torso poses: (rotations (F, S, 3, 3), translations (F, S, 3),
    costs (F, S)), best first, S <= MAX_CANDIDATES; a frame with fewer repeats its last at an
    infinite cost. A frame without a planar solution in front of the camera starts from the
    nearest such frame's; only a clip without any raises VidmocapError."""
    frames = len(xy)
    xy_torso = xy[:, TORSO_INDEX]
    conf_torso = confidence[:, TORSO_INDEX]
    scale = torso_scale_px(xy)
    cos_merge = np.cos(MERGE_ANGLE_RAD)
    per_frame = []
    for t in range(frames):
        kept = []
        for rotation, translation in planar_starts(xy_torso[t], model, focal_px, principal_point):
            # starts as close as the merge angle refine to one pose: fit only the first
            if all(0.5 * (np.sum(r * rotation) - 1.0) < cos_merge for r, _t in kept):
                kept.append((rotation, translation))
        per_frame.append(kept)
    found = np.flatnonzero([len(kept) > 0 for kept in per_frame])
    if found.size == 0:
        raise VidmocapError("no frame has a torso pose in front of the camera; check the focal "
                            "length and the torso's tracks")
    owner, starts_r, starts_t = [], [], []
    for t in range(frames):
        # a frame without a planar solution in front of the camera (a trunk seen end-on, bent
        # towards the camera) starts from the nearest frame's
        source = per_frame[t] or per_frame[found[np.abs(found - t).argmin()]]
        for rotation, translation in source:
            owner.append(t)
            starts_r.append(rotation)
            starts_t.append(translation)
    owner = np.array(owner, dtype=np.int64)
    rotations, translations, costs = fit_torso_poses(
        xy_torso[owner], conf_torso[owner], scale[owner], model, focal_px, principal_point,
        np.array(starts_r), np.array(starts_t))
    out_r = np.zeros((frames, MAX_CANDIDATES, 3, 3))
    out_t = np.zeros((frames, MAX_CANDIDATES, 3))
    out_cost = np.full((frames, MAX_CANDIDATES), np.inf)
    for t in range(frames):
        mine = np.flatnonzero(owner == t)
        mine = mine[np.argsort(costs[mine])]
        # cos of the angle between two rotations: (trace(A B^T) - 1) / 2
        cosine = 0.5 * (np.einsum("aij,bij->ab", rotations[mine], rotations[mine]) - 1.0)
        kept = []
        for k in range(len(mine)):
            if len(kept) == MAX_CANDIDATES:
                break
            if all(cosine[k, j] < cos_merge for j in kept):
                kept.append(k)
        for s in range(MAX_CANDIDATES):
            k = mine[kept[min(s, len(kept) - 1)]]
            out_r[t, s], out_t[t, s] = rotations[k], translations[k]
            out_cost[t, s] = costs[k] if s < len(kept) else np.inf
    return out_r, out_t, out_cost


def choose_torso_poses(xy, confidence, focal_px, principal_point, lengths, *, fps=30.0,
                       cue=None):
    """The torso's poses chosen over the clip: (axes (F, 3, 3), chest_depth (F,) m). axes: rows
    the unit left, up and forwards (left x up) in camera space, as the rows the key triangle's
    choice compares (core.skeleton.key_triangle.body_axes); chest_depth: the chosen pose's chest
    (the body frame's origin) z in camera space.

    xy (F, 16, 2) px, confidence (F, 16) in [0, 1], lengths {bone or "shoulder_width": m}.
    frame_candidates per frame; chosen over the clip by core.skeleton.key_triangle.choose_body_turn
    (as the key triangle's candidates are) with the robust reprojection cost
    (REPROJECTION_WEIGHT) as their own cost; then core.skeleton.key_triangle.smooth_turns. fps: the clip's frame rate (frames per second);
    cue: None or a core.skeleton.model_depth.ModelCue (choose_body_turn).
    """
    model = torso_model(lengths)
    rotations, translations, costs = frame_candidates(xy, confidence, model, focal_px,
                                                      principal_point)
    frames = len(costs)
    unary = np.where(np.isfinite(costs), REPROJECTION_WEIGHT * costs, 1e6)
    # each candidate's key triangle (its first three points)
    keys = np.einsum("fsij,kj->fski", rotations, model[:3]) + translations[:, :, None]
    path = choose_body_turn(keys, unary, xy, confidence, fps=fps, cue=cue)
    chosen = np.arange(frames), path
    turns = smooth_turns(rotations[chosen], fps)
    # the body frame's X (left) and Z (up) in the camera: columns of R
    left, up = turns[:, :, 0], turns[:, :, 2]
    return np.stack([left, up, np.cross(left, up)], axis=1), translations[chosen][:, 2]
