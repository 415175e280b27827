"""Benchmark metrics for 2D joint tracks and 3D skeletons (definitions of ../shared/bench/README.md).

The reference scorer is ../shared/bench/score.py; these functions compute the same numbers without
its rounding, on arrays in ``JOINTS`` order, so the project can score itself and check the two agree.

2D (frames 2..N, the scored joints; frame 1 is given to the tracker):
    torso_px       median over frames of the true neck-to-pelvis length, pixels
    e[j, t]        |pred - true| / torso_px; a missing (NaN) prediction counts as infinitely far
    mean_err       mean of min(e, 2)
    pck10, pck20   share of joint-frames with e <= 0.1, e <= 0.2
    lost           share of joint-frames with e > 0.5
    pck20_visible / pck20_occluded   pck20 over the joint-frames the truth flags visible / hidden
3D (all frames, all 16 joints; camera space, metres in, millimetres out):
    mpjpe_mm       mean joint error after moving the predicted pelvis onto the true one, per frame
    pa_mpjpe_mm    mean joint error after the best similarity transform per frame (Procrustes)
    abs_mpjpe_mm   mean joint error with no alignment (depth and scale count)
    accel_mm       mean norm of the error of the joints' second differences, mm per frame^2
    bone_spread_mm mean over the 15 bones of the standard deviation over frames of the predicted
                   bone length (a rigid body has 0)
"""

import numpy as np

from ..body import JOINT_INDEX, bone_lengths_over_frames

ERROR_CAP = 2.0
PCK10_THRESHOLD = 0.1
PCK20_THRESHOLD = 0.2
LOST_THRESHOLD = 0.5


def torso_px(true_xy):
    """Median true neck-to-pelvis length in pixels; true_xy: (F, 16, 2) float64 pixels."""
    neck = true_xy[:, JOINT_INDEX["neck"]]
    pelvis = true_xy[:, JOINT_INDEX["pelvis"]]
    return float(np.median(np.linalg.norm(neck - pelvis, axis=1)))


def normalised_errors(pred_xy, true_xy, scored):
    """Error of every scored joint on frames 2..N in torso lengths: (len(scored), F - 1) float64.

    pred_xy, true_xy: (F, 16, 2) pixels (NaN in pred_xy = no prediction, counted as +inf);
    scored: sequence of joint indices.
    """
    scored = list(scored)
    # e[j, t] = ||p[t, j] - g[t, j]|| / torso_px, over t = 2..N (frame 1 is the given marker)
    err = np.linalg.norm(pred_xy[1:, scored] - true_xy[1:, scored], axis=2).T
    err = np.where(np.isnan(err), np.inf, err)
    return err / torso_px(true_xy)


def score_2d(pred_xy, true_xy, visible, scored):
    """The 2D metrics as a dict of floats (keys as score.py's, unrounded).

    pred_xy, true_xy: (F, 16, 2) float64 pixels, frame 1 first; visible: (F, 16) bool, the truth's
    visibility flags; scored: joint indices that count. pck20_visible / pck20_occluded are present
    only when some scored joint-frame is visible / hidden.
    """
    scored = list(scored)
    e = normalised_errors(pred_xy, true_xy, scored)
    vis = np.asarray(visible, bool)[1:, scored].T
    out = {"torso_px": torso_px(true_xy),
           "mean_err": float(np.mean(np.minimum(e, ERROR_CAP))),
           "pck10": float(np.mean(e <= PCK10_THRESHOLD)),
           "pck20": float(np.mean(e <= PCK20_THRESHOLD)),
           "lost": float(np.mean(e > LOST_THRESHOLD))}
    if vis.any():
        out["pck20_visible"] = float(np.mean(e[vis] <= PCK20_THRESHOLD))
    if (~vis).any():
        out["pck20_occluded"] = float(np.mean(e[~vis] <= PCK20_THRESHOLD))
    return out


def procrustes_align(source, target):
    """Best similarity transform (scale, rotation, translation) of source onto target.

    source, target: (K, 3) float64; returns source transformed, (K, 3). Umeyama's solution:
    U S V^T = svd(X0^T Y0), R = U D V^T with D = diag(1, 1, sign det(U V^T)),
    s = trace(S D) / ||X0||^2, result = s X0 R + mean(target).
    """
    source_mean, target_mean = source.mean(0), target.mean(0)
    x0, y0 = source - source_mean, target - target_mean
    u, sing, vt = np.linalg.svd(x0.T @ y0)
    d = np.diag([1.0, 1.0, np.sign(np.linalg.det(u @ vt))])
    rotation = u @ d @ vt
    scale = (sing * np.diag(d)).sum() / (x0 ** 2).sum()
    return scale * x0 @ rotation + target_mean


def score_3d(pred_xyz, true_xyz):
    """The 3D metrics as a dict of floats in millimetres (keys as score.py's, unrounded).

    pred_xyz, true_xyz: (F, 16, 3) float64, metres, camera space, frame 1 first.
    """
    pelvis = JOINT_INDEX["pelvis"]
    # relative error: (P - P_pelvis) - (G - G_pelvis)
    rel = (pred_xyz - pred_xyz[:, pelvis:pelvis + 1]) - (true_xyz - true_xyz[:, pelvis:pelvis + 1])
    pa = np.array([np.linalg.norm(procrustes_align(p, g) - g, axis=1).mean()
                   for p, g in zip(pred_xyz, true_xyz)])
    # acceleration error: || (P[t+1] - 2P[t] + P[t-1]) - (G[t+1] - 2G[t] + G[t-1]) ||
    if len(pred_xyz) > 2:
        accel = np.linalg.norm(np.diff(pred_xyz, 2, axis=0) - np.diff(true_xyz, 2, axis=0), axis=2)
    else:
        accel = np.zeros(1)
    return {"mpjpe_mm": float(np.linalg.norm(rel, axis=2).mean() * 1000),
            "pa_mpjpe_mm": float(pa.mean() * 1000),
            "abs_mpjpe_mm": float(np.linalg.norm(pred_xyz - true_xyz, axis=2).mean() * 1000),
            "accel_mm": float(accel.mean() * 1000),
            "bone_spread_mm": bone_spread_mm(pred_xyz)}


def bone_spread_mm(xyz):
    """Mean over bones of the standard deviation over frames of the bone length, mm; xyz in metres."""
    return float(bone_lengths_over_frames(xyz).std(axis=0).mean() * 1000)
