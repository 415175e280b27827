"""The focal length from the clip itself, when the user does not know it.

Under a wrong focal length the reconstruction is stretched or squashed in depth, so bones that
turn towards or away from the camera cannot keep one length while reprojecting onto their
tracks. Each candidate focal length (a geometric grid over ``SolveOptions.focal_range_px``
times the image's larger side) is scored by the refinement's final cost (reprojection, constant
bone lengths, smooth motion) on a subsample of the clip; the best is sharpened by a parabola in
log focal through it and its neighbours. When the best is an end of the range the clip shows
too little perspective to tell; then a 50 mm lens on a 36 mm sensor is assumed and the result
says so ("source": "fallback (50 mm)").
"""

import numpy as np

from .errors import VidmocapError

GRID_SIZE = 13
MAX_FRAMES = 60
FALLBACK_FOCAL_MM = 50.0
FALLBACK_SENSOR_MM = 36.0


def focal_cost(xy, confidence, focal_px, principal_point, *, height_m, options):
    """The refinement's final cost (sum of squared scaled residuals) under ``focal_px``."""
    from .reconstruct import clip_bone_lengths, reconstruct_joints, table_lengths, track_noise_px
    from .refine import ClipProblem, refine_clip

    table = table_lengths(height_m)
    lengths = clip_bone_lengths(xy, confidence, focal_px, principal_point, table, height_m,
                                options=options, noise_px=track_noise_px(xy))
    xyz = reconstruct_joints(xy, confidence, focal_px, principal_point, lengths, options=options)
    xyz, lengths = refine_clip(xyz, xy, confidence, focal_px, principal_point, lengths,
                               height_m=height_m, free_lengths=True,
                               max_evaluations=options.refine_max_evaluations)
    problem = ClipProblem(xy, confidence, focal_px, principal_point, lengths, height_m, False)
    residual = problem.residuals(xyz.ravel())
    return float(np.sum(residual[:problem.n_reproj + problem.n_bone] ** 2))


def estimate_focal(xy, confidence, principal_point, image_size, *, height_m, options):
    """(focal_px, {"focal_px", "source": "estimated" or "fallback (50 mm)",
    "candidates": [[f, cost], ...]})."""
    step = max(1, int(np.ceil(len(xy) / MAX_FRAMES)))
    sample_xy, sample_conf = xy[::step], confidence[::step]
    if len(sample_xy) < 2:
        sample_xy, sample_conf = xy, confidence
    low, high = options.focal_range_px
    candidates = max(image_size) * np.geomspace(low, high, GRID_SIZE)
    costs = []
    for focal in candidates:
        try:
            costs.append(focal_cost(sample_xy, sample_conf, focal, principal_point,
                                    height_m=height_m, options=options))
        except VidmocapError:
            costs.append(np.inf)
    costs = np.array(costs)
    if not np.isfinite(costs).any():
        raise VidmocapError("cannot estimate the focal length: no candidate reconstructs the "
                            "clip; give it with --focal-mm/--sensor-mm or --focal-px")
    best = int(np.argmin(costs))
    focal = float(candidates[best])
    reliable = 0 < best < GRID_SIZE - 1
    if not reliable:
        # the cost keeps falling towards an end of the range: the clip does not tell the focal
        # length (too little perspective); fall back on a 50 mm lens on a 36 mm sensor
        focal = FALLBACK_FOCAL_MM / FALLBACK_SENSOR_MM * max(image_size)
    elif np.isfinite(costs[best - 1:best + 2]).all():
        # vertex of the parabola through three equally spaced points in log focal
        c_prev, c_best, c_next = costs[best - 1:best + 2]
        curvature = c_prev - 2.0 * c_best + c_next
        if curvature > 0:
            offset = 0.5 * (c_prev - c_next) / curvature
            log_step = np.log(candidates[1] / candidates[0])
            focal = float(candidates[best] * np.exp(offset * log_step))
    info = {"focal_px": focal, "source": "estimated" if reliable else "fallback (50 mm)",
            "candidates": [[round(float(f), 2), round(float(c), 3)]
                           for f, c in zip(candidates, costs)]}
    return focal, info
