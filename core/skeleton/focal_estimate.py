"""The focal length from the clip itself, when the user does not know it.

Two cues, in order: the figure walking upright as a vertical reference (core.skeleton.upright_focal),
used when it is well conditioned (a tilted camera, a figure travelling over the floor), with
"source": "estimated (upright figure)"; else the bone lengths' constancy below, "source":
"estimated (bone lengths)"; else a 50 mm lens, "source": "fallback (50 mm)".

Under a wrong focal length the reconstruction is stretched or squashed in depth, so bones that
turn towards or away from the camera cannot keep one length while reprojecting onto their
tracks. Each candidate focal length (a geometric grid over ``SolveOptions.focal_range_px``
times the image's larger side) is scored by how far the refined bones stray from one length
over the clip (the refinement's bone-length residuals, on a subsample of the clip: the focal
length under which the bone lengths stay most constant). On synthetic walks the reprojection
part of the refinement's cost pulls the minimum long; the bone part alone does not. The cost curve is a broad valley overlaid with jumps
where a limb's near/far choice flips between neighbouring candidates, so its minimum is read
from a parabola fitted by least squares to log cost over log focal on the whole grid (not from
the best candidate and its two neighbours, which follows the jumps). When that parabola does
not open upwards, its vertex lies outside the range, or the curve's scatter about it leaves the
vertex uncertain by more than MAX_VERTEX_LOG_SE in log f (its standard error from the fit's
covariance, to first order in the coefficients), the clip shows too little perspective to
tell; then a 50 mm lens on a 36 mm sensor is assumed and the result says so ("source":
"fallback (50 mm)"). The uncertainty test is what tells a curve with a minimum from a noisy
curve that happens to bend upwards: on synthetic walks 3.5 m to 1.5 m from the camera the
vertex's standard error is 0.03-0.05 and the estimate within 10 %; on renders 3-7 m away
(true 2D) the curves that bent upwards inside the range had 0.22-1.3 and vertices 0.5-2
times the true focal.

Why it is weak: a tree of bones with known lengths fits any single frame exactly under any
focal length (each joint is a ray-sphere intersection), and under weak perspective f and the
distance trade off exactly; only the body's depth relief against its distance (perspective)
and the refinement's priors tell f. docs/reconstruction.md gives its limits, docs/history.md
what was measured.
"""

import dataclasses

import numpy as np

from .bone_lengths import clip_bone_lengths, table_lengths, track_noise_px
from .reconstruct import reconstruct_joints
from .refine import ClipProblem, refine_clip
from .upright_focal import upright_focal
from ..errors import VidmocapError

GRID_SIZE = 13
MAX_FRAMES = 60
FALLBACK_FOCAL_MM = 50.0
FALLBACK_SENSOR_MM = 36.0
# the refinement's residual evaluations per candidate (fewer than a solve's: 13 candidates)
REFINE_EVALUATIONS = 30
# The candidates are scored without the solve's in-plane choice, which trades bone length for
# stability and flattens the bone-length cue, and with soft_l1 on every residual, and with each
# joint's own jitter (core.skeleton.bone_lengths.track_noise_px, not the solve's leg jitter cap):
# on synthetic walks the in-plane choice, the solve's Cauchy loss and the leg cap each made the
# estimate worse (tests/test_reconstruct.py holds one such walk).
REFINE_LOSS = "soft_l1"
# the largest standard error (log f) of the cost curve's vertex that counts as an estimate: the
# upright-figure cue's spread limit (core.skeleton.upright_focal.MAX_LOG_SPREAD), one tolerance for both
MAX_VERTEX_LOG_SE = 0.12


def focal_cost(xy, confidence, focal_px, principal_point, *, height_m, options, fps=30.0):
    """How far the bones stray from constant lengths after the refinement under ``focal_px``:
    the sum of squared bone-length residuals (core.skeleton.refine, in units of SIGMA_LENGTH_M); fps:
    the frame rate of the frames xy (frames per second)."""
    # without the in-plane choice (see REFINE_LOSS) and the torso pose (13 candidates' worth of
    # torso fits, and the focal estimates came out no worse without it)
    options = dataclasses.replace(options, in_plane_choice=False, torso_pose=False)
    table = table_lengths(height_m)
    lengths = clip_bone_lengths(xy, confidence, focal_px, principal_point, table, height_m,
                                options=options, noise_px=track_noise_px(xy), fps=fps)
    xyz = reconstruct_joints(xy, confidence, focal_px, principal_point, lengths, options=options,
                             fps=fps)
    xyz, lengths = refine_clip(xyz, xy, confidence, focal_px, principal_point, lengths,
                               height_m=height_m, free_lengths=True,
                               max_evaluations=REFINE_EVALUATIONS, loss=REFINE_LOSS, fps=fps)
    problem = ClipProblem(xy, confidence, focal_px, principal_point, lengths, height_m, False)
    residual = problem.residuals(xyz.ravel())
    return float(np.sum(residual[problem.n_reproj:problem.n_reproj + problem.n_bone] ** 2))


def _costs(candidates, xy, confidence, principal_point, height_m, options, fps, progress):
    """focal_cost of each candidate (N,) px: (N,), inf where it does not reconstruct;
    progress(done, N) before each candidate (and once all are done), or None."""
    costs = []
    for done, focal in enumerate(candidates):
        if progress is not None:
            progress(done, len(candidates))
        try:
            costs.append(focal_cost(xy, confidence, focal, principal_point,
                                    height_m=height_m, options=options, fps=fps))
        except VidmocapError:
            costs.append(np.inf)
    if progress is not None:
        progress(len(candidates), len(candidates))
    return np.array(costs)


def vertex_log_se(x, y):
    """The parabola y ~ a x^2 + b x + c fitted by least squares to points x, y (N,) (N >= 4):
    (a, vertex -b / (2 a), the vertex's standard error), the error to first order from the
    coefficients' covariance (numpy.polyfit's, scaled by the residuals' variance), in the units
    of x."""
    (a, b, _c), cov = np.polyfit(x, y, 2, cov=True)
    vertex = -b / (2.0 * a)
    gradient = np.array([b / (2.0 * a * a), -1.0 / (2.0 * a), 0.0])
    return float(a), float(vertex), float(np.sqrt(max(gradient @ cov @ gradient, 0.0)))


def curve_minimum(candidates, costs):
    """(focal px, reliable, vertex's standard error in log f or None) from candidate focal
    lengths (N,) px and their costs (N,).

    log cost ~ a x^2 + b x + c with x = log focal, least squares over the finite costs; the
    vertex x = -b / (2 a) is the estimate, reliable when a > 0, it lies inside the range and
    its standard error (vertex_log_se) is at most MAX_VERTEX_LOG_SE.
    """
    finite = np.isfinite(costs) & (costs > 0)
    if finite.sum() < 4:
        return float(candidates[int(np.argmin(costs))]), False, None
    x = np.log(candidates[finite])
    a, vertex, error = vertex_log_se(x, np.log(costs[finite]))
    if a <= 0:
        return float(candidates[int(np.argmin(costs))]), False, None
    reliable = x.min() < vertex < x.max() and error <= MAX_VERTEX_LOG_SE
    # a vertex beyond the range is reported at the range's end (it is no estimate)
    return float(np.exp(np.clip(vertex, x.min(), x.max()))), bool(reliable), error


def estimate_focal(xy, confidence, principal_point, image_size, *, height_m, options, fps=30.0,
                   frame_numbers=None, progress=None):
    """(focal_px, info) from tracks xy (F, 16, 2) px at ``fps`` frames per second (frame_numbers
    (F,): the frames' numbers, default 0..F-1). First the upright figure as a vertical reference
    (core.skeleton.upright_focal), when it is well conditioned; else the bone-length cost's minimum;
    else a 50 mm lens. info: {"focal_px", "source": "estimated (upright figure)", "estimated
    (bone lengths)" or "fallback (50 mm)", "upright": core.skeleton.upright_focal's info (why it was
    refused), "candidates": [[f, cost], ...] and "vertex_log_se" (the bone-length grid and its
    minimum's standard error in log f, when it was searched)}.
    progress: callable(done, total) over the grid's candidates, or None; an exception it raises
    stops the search and propagates."""
    frame_numbers = np.arange(len(xy)) if frame_numbers is None else np.asarray(frame_numbers)
    focal, upright = upright_focal(xy, confidence, frame_numbers / fps, principal_point,
                                   image_size, height_m=height_m,
                                   focal_range=options.focal_range_px)
    if focal is not None:
        return focal, {"focal_px": focal, "source": "estimated (upright figure)",
                       "upright": upright}
    step = max(1, int(np.ceil(len(xy) / MAX_FRAMES)))
    sample_xy, sample_conf = xy[::step], confidence[::step]
    if len(sample_xy) < 2:
        sample_xy, sample_conf, step = xy, confidence, 1
    low, high = options.focal_range_px
    candidates = max(image_size) * np.geomspace(low, high, GRID_SIZE)
    costs = _costs(candidates, sample_xy, sample_conf, principal_point, height_m, options,
                   fps / step, progress)
    if not np.isfinite(costs).any():
        raise VidmocapError("cannot estimate the focal length: no candidate reconstructs the "
                            "clip; give it with --focal-mm/--sensor-mm or --focal-px")
    focal, reliable, error = curve_minimum(candidates, costs)
    if not reliable:
        # the cost does not rise on both sides: the clip does not tell the focal length (too
        # little perspective); fall back on a 50 mm lens on a 36 mm sensor
        focal = FALLBACK_FOCAL_MM / FALLBACK_SENSOR_MM * max(image_size)
    info = {"focal_px": focal,
            "source": "estimated (bone lengths)" if reliable else "fallback (50 mm)",
            "upright": upright,
            "vertex_log_se": None if error is None else round(error, 3),
            "candidates": [[round(float(f), 2), round(float(c), 3)]
                           for f, c in zip(candidates, costs)]}
    return focal, info
