"""The focal length from a figure walking upright on a level floor.

The classical "walking human as a vertical reference" cue (Lv, Zhao & Nevatia, "Camera
calibration from video of a walking human", PAMI 2006; Krahnstoever & Mendonca, "Bayesian
autocalibration for surveillance", ICCV 2005): on upright frames the head top stands above the
feet at a constant height, so the head-to-feet segments over the clip are images of parallel
vertical 3D segments of one length. They meet at the vertical vanishing point v, the lines
through two frames' heads and through their feet meet on the horizon, and with square pixels
and the principal point c at the image centre f^2 = |v - c| * d(c, horizon). Here both are
fitted at once as a camera model, as Krahnstoever & Mendonca do: the world's up direction in
camera space n(tilt, roll), the focal f and the figure's height s in units of the camera's
height above the ankles. Each frame's foot point (between the ankles) is cast onto the plane
n . X = -1 and its head top predicted s above it:

    X_foot = -d / (n . d),  d = ((u - cx) / f, (v - cy) / f, 1),
    X_head = X_foot + s (n + LEAN * travel / sqrt(|travel|^2 + TRAVEL_SPEED_MPS^2)),

travel: the floor velocity of X_foot (m/s, smoothed over TRAVEL_SMOOTH_S). A walker's head
top leads the mid-ankles along the direction of travel by a few per cent of its height (in
motion-capture walks and core.sample's walker; LEAN = 0.07 +- 0.02 covers them). Without it
the focal comes out well short even from true 3D, and it cannot be fitted instead: for a
straight walk any focal explains the segments with some lean.
Heads and feet are averaged over STRIDE_SMOOTH_S first (the lead swings with the gait). The
head's miss is scored as a share of the frame's head-to-foot length (Cauchy loss: bent and
leaning frames are outliers) and minimised by scipy's least squares from a few starts. No
static camera is needed, only one that keeps its tilt and its height (a pan is fine).

The cue vanishes when the camera looks level (v at infinity), when the figure does not move
over the floor (one segment), or when it walks across the view at one depth (no horizon), and
a camera that tilts during the clip breaks the model, as does a runner (a larger, changing
lean). So the focal is refused (None) unless the figure travels, the fitted tilt is clear of
level, the focal lies inside the range, the figure walks (MAX_WALK_SPEED_MPS) and the focal's
spread (a jackknife over blocks of the clip, and the change over the lean's +- LEAN_SD) stays
within MAX_LOG_SPREAD.
"""

import numpy as np
from scipy.ndimage import gaussian_filter1d
from scipy.optimize import least_squares

from ..body import JOINT_INDEX, REST_POSE_UNIT

HEAD = JOINT_INDEX["head_top"]
NECK = JOINT_INDEX["neck"]
PELVIS = JOINT_INDEX["pelvis"]
ANKLES = [JOINT_INDEX["ankle_l"], JOINT_INDEX["ankle_r"]]
# the ankle joint's height as a share of the standing height
ANKLE_HEIGHT_SHARE = REST_POSE_UNIT["ankle_l"][2]
# an upright frame: head top, neck, pelvis and mid-ankles in order down the image, the
# head-to-feet segment within this angle of the image's vertical, every point confident
MAX_SEGMENT_LEAN_DEG = 25.0
MIN_CONFIDENCE = 0.3
MIN_UPRIGHT_FRAMES = 20
# the foot points' spread (rms, px) over the clip, as a share of the median segment length
MIN_TRAVEL = 0.25
# heads and feet averaged over this (s) against the gait's swing; then at most this many frames
STRIDE_SMOOTH_S = 0.5
MAX_FIT_FRAMES = 100
# the head's lead: LEAN (+- LEAN_SD) times the height along the floor velocity smoothed over
# TRAVEL_SMOOTH_S s, fading out below TRAVEL_SPEED_MPS
LEAN = 0.07
LEAN_SD = 0.02
# the lean is a walker's: a faster figure (median floor speed, m/s) is refused (on synthetic
# runs the focal came out wrong by tens of per cent while its spread stayed small)
MAX_WALK_SPEED_MPS = 2.0
TRAVEL_SMOOTH_S = 0.3
TRAVEL_SPEED_MPS = 0.2
# Cauchy scale of the head's miss, as a share of the frame's head-to-foot length
RESIDUAL_SCALE = 0.02
MAX_TILT_RAD = np.radians(45.0)
MAX_ROLL_RAD = np.radians(20.0)
MIN_TILT_DEG = 2.0
JACKKNIFE_BLOCKS = 5
# refusals: a focal within BOUND_MARGIN (log f) of the range's ends, or a spread beyond
# MAX_LOG_SPREAD (log f, ~ relative error; set on random synthetic walks, docs/history.md)
BOUND_MARGIN = 0.05
MAX_LOG_SPREAD = 0.12


def upright_frames(xy, confidence, image_size):
    """(heads (F, 2) px, feet (F, 2) px, weights (F,)) from tracks xy (F, 16, 2) px and
    confidence (F, 16): the head top, the mid-ankles and, on upright frames with every point
    inside the image, the least confidence of the three (0 elsewhere)."""
    xy = np.asarray(xy, dtype=np.float64)
    confidence = np.asarray(confidence, dtype=np.float64)
    heads = xy[:, HEAD]
    feet = xy[:, ANKLES].mean(axis=1)
    segment = feet - heads
    upright = ((heads[:, 1] < xy[:, NECK, 1]) & (xy[:, NECK, 1] < xy[:, PELVIS, 1])
               & (xy[:, PELVIS, 1] < feet[:, 1])
               & (np.abs(segment[:, 0]) < np.tan(np.radians(MAX_SEGMENT_LEAN_DEG)) * segment[:, 1]))
    points = xy[:, [HEAD] + ANKLES]
    inside = ((points >= 0) & (points <= np.asarray(image_size) - 1.0)).all(axis=(1, 2))
    weight = confidence[:, [HEAD] + ANKLES].min(axis=1)
    keep = upright & inside & (weight >= MIN_CONFIDENCE)
    return heads, feet, np.where(keep, weight, 0.0)


def stride_average(points, weights, times):
    """points (F, 2) averaged by a Gaussian of STRIDE_SMOOTH_S seconds over time, weighted by
    weights (F,) (frames of weight 0 do not count); times (F,) s."""
    sigma = STRIDE_SMOOTH_S / max(float(np.median(np.diff(times))), 1e-6)
    total = np.maximum(gaussian_filter1d(weights, sigma, mode="nearest"), 1e-12)
    return gaussian_filter1d(points * weights[:, None], sigma, axis=0, mode="nearest") \
        / total[:, None]


def up_direction(tilt, roll):
    """The world's up (3,) in camera space (x right, y down, z forward) for a camera pitched
    down by ``tilt`` and rolled by ``roll`` (radians): (0, -1, 0) for a level camera."""
    return np.array([np.sin(roll) * np.cos(tilt), -np.cos(roll) * np.cos(tilt), -np.sin(tilt)])


def floor_points(params, feet, principal_point):
    """Foot points (F, 3) in camera space, in units of the camera's height above the foot plane:
    foot pixels (F, 2) cast onto n . X = -1 under params (log f, tilt, roll, log s)."""
    focal = np.exp(params[0])
    up = up_direction(params[1], params[2])
    rays = np.column_stack([(feet - principal_point) / focal, np.ones(len(feet))])
    # a foot at or above the horizon (n . d >= 0) cannot lie on the floor below the camera
    along = np.minimum(rays @ up, -1e-6)
    return -rays / along[:, None]


def floor_velocity(params, feet, times, principal_point, *, figure_height_m):
    """The feet's velocity along the floor (F, 3) m/s in camera space, smoothed over
    TRAVEL_SMOOTH_S, from foot pixels (F, 2) at ``times`` (F,) s under params (log f, tilt,
    roll, log s); figure_height_m: head top above the ankles, metres."""
    up = up_direction(params[1], params[2])
    sigma = TRAVEL_SMOOTH_S / max(float(np.median(np.diff(times))), 1e-6)
    path = gaussian_filter1d(floor_points(params, feet, principal_point), sigma, axis=0,
                             mode="nearest")
    # camera heights per second -> metres per second: the camera is figure / s high
    travel = np.gradient(path, times, axis=0) * (figure_height_m / np.exp(params[3]))
    return travel - np.outer(travel @ up, up)


def predict_heads(params, feet, times, principal_point, *, lean, figure_height_m):
    """Head tops (F, 2) px predicted from foot points (F, 2) px at ``times`` (F,) s under params
    (log f, tilt rad, roll rad, log s), leading the feet by ``lean`` times the figure's height
    along the direction of travel; figure_height_m: head top above the ankles, metres."""
    focal = np.exp(params[0])
    up = up_direction(params[1], params[2])
    height = np.exp(params[3])
    head = floor_points(params, feet, principal_point) + height * up
    if lean:
        travel = floor_velocity(params, feet, times, principal_point,
                                figure_height_m=figure_height_m)
        speed = np.linalg.norm(travel, axis=1, keepdims=True)
        head += lean * height * travel / np.sqrt(speed ** 2 + TRAVEL_SPEED_MPS ** 2)
    depth = np.maximum(head[:, 2], 1e-6)
    return focal * head[:, :2] / depth[:, None] + principal_point


def _residuals(params, heads, feet, times, keep, root_weight, principal_point, lean,
               figure_height_m):
    predicted = predict_heads(params, feet, times, principal_point, lean=lean,
                              figure_height_m=figure_height_m)[keep]
    scale = RESIDUAL_SCALE * np.hypot(*(feet[keep] - heads[keep]).T)
    return ((predicted - heads[keep]) * (root_weight / scale)[:, None]).ravel()


def fit_upright_camera(heads, feet, weights, times, principal_point, focal_bounds_px, *,
                       lean, figure_height_m, start=None):
    """Least-squares params (log f, tilt, roll, log s) (4,) for head tops and foot points
    (F, 2) px at ``times`` (F,) s, weighted by ``weights`` (F,) (0: left out of the cost), with
    f within focal_bounds_px (low, high) px; from ``start`` or the best of six starts."""
    keep = weights > 0
    lower = np.array([np.log(focal_bounds_px[0]), -MAX_TILT_RAD, -MAX_ROLL_RAD, np.log(0.05)])
    upper = np.array([np.log(focal_bounds_px[1]), MAX_TILT_RAD, MAX_ROLL_RAD, np.log(20.0)])
    if start is not None:
        starts = [start]
    else:
        # under a level camera the segment's image length is s (v_foot - cy): s's start
        below = np.maximum(feet[keep, 1] - principal_point[1], 1.0)
        height = float(np.median((feet[keep, 1] - heads[keep, 1]) / below))
        middle = np.sqrt(focal_bounds_px[0] * focal_bounds_px[1])
        starts = [np.array([np.log(k * middle), np.radians(tilt), 0.0, np.log(height)])
                  for k in (0.5, 1.0, 2.0) for tilt in (-8.0, 8.0)]
    args = (heads, feet, times, keep, np.sqrt(weights[keep]), principal_point, lean,
            figure_height_m)
    best = None
    for x0 in starts:
        result = least_squares(_residuals, np.clip(x0, lower + 1e-6, upper - 1e-6), args=args,
                               loss="cauchy", bounds=(lower, upper),
                               x_scale=[0.3, 0.05, 0.02, 0.3], max_nfev=200)
        if best is None or result.cost < best.cost:
            best = result
    return best.x


def upright_focal(xy, confidence, times, principal_point, image_size, *, height_m,
                  focal_range):
    """(focal px or None, info) from tracks xy (F, 16, 2) px with confidence (F, 16) at
    ``times`` (F,) s of a W x H ``image_size``, the figure ``height_m`` tall (standing), the
    focal searched within focal_range (min, max) times the larger image side. info:
    {"focal_px", "tilt_deg", "speed_mps", "log_spread", "upright_frames", "refused": the reason
    or None};
    the focal is None when the cue is refused (see the module's docstring)."""
    heads, feet, weights = upright_frames(xy, confidence, image_size)
    times = np.asarray(times, dtype=np.float64)
    principal_point = np.asarray(principal_point, dtype=np.float64)
    keep = weights > 0
    info = {"focal_px": None, "upright_frames": int(keep.sum()), "refused": None}
    if keep.sum() < MIN_UPRIGHT_FRAMES:
        info["refused"] = f"{keep.sum()} upright frames, fewer than {MIN_UPRIGHT_FRAMES}"
        return None, info
    travel = np.linalg.norm(feet[keep].std(axis=0))
    body = np.median(np.hypot(*(feet[keep] - heads[keep]).T))
    if travel < MIN_TRAVEL * body:
        info["refused"] = (f"the feet travel {travel / body:.2f} body lengths, under "
                           f"{MIN_TRAVEL}")
        return None, info
    heads, feet = stride_average(heads, weights, times), stride_average(feet, weights, times)
    # the stride averages vary slowly: every step-th frame is enough (and keeps it fast)
    step = max(1, int(np.ceil(len(times) / MAX_FIT_FRAMES)))
    heads, feet, weights, times = heads[::step], feet[::step], weights[::step], times[::step]
    keep = weights > 0
    bounds = max(image_size) * np.asarray(focal_range, dtype=np.float64)
    figure = height_m * (1.0 - ANKLE_HEIGHT_SHARE)

    def fit(w, lean=LEAN, start=None):
        return fit_upright_camera(heads, feet, w, times, principal_point, bounds, lean=lean,
                                  figure_height_m=figure, start=start)

    params = fit(weights)
    tilt = float(np.degrees(params[1]))
    info.update(focal_px=round(float(np.exp(params[0])), 1), tilt_deg=round(tilt, 2))
    if not np.log(bounds[0]) + BOUND_MARGIN < params[0] < np.log(bounds[1]) - BOUND_MARGIN:
        info["refused"] = "the focal lies at an end of the searched range"
        return None, info
    if abs(tilt) < MIN_TILT_DEG:
        info["refused"] = f"the camera's tilt {tilt:.1f} deg is under {MIN_TILT_DEG}"
        return None, info
    speed = np.median(np.linalg.norm(floor_velocity(params, feet, times, principal_point,
                                                    figure_height_m=figure)[keep], axis=1))
    info["speed_mps"] = round(float(speed), 2)
    if speed > MAX_WALK_SPEED_MPS:
        info["refused"] = (f"the figure runs ({speed:.1f} m/s, over {MAX_WALK_SPEED_MPS}): the "
                           "lean is a walker's")
        return None, info
    # the spread of log f: a jackknife over blocks of the upright frames (each left out in
    # turn; variance (K - 1) / K * the sum of squared deviations) and half the change between
    # the lean's -LEAN_SD and +LEAN_SD, added in quadrature
    left_out = []
    for block in np.array_split(np.flatnonzero(keep), JACKKNIFE_BLOCKS):
        w = weights.copy()
        w[block] = 0.0
        left_out.append(fit(w, start=params)[0])
    left_out = np.array(left_out)
    jackknife = np.sqrt((JACKKNIFE_BLOCKS - 1) / JACKKNIFE_BLOCKS
                        * np.sum((left_out - left_out.mean()) ** 2))
    lean_change = 0.5 * abs(fit(weights, LEAN + LEAN_SD, params)[0]
                            - fit(weights, LEAN - LEAN_SD, params)[0])
    spread = float(np.hypot(jackknife, lean_change))
    info["log_spread"] = round(spread, 3)
    if spread > MAX_LOG_SPREAD:
        info["refused"] = f"the focal's spread {spread:.2f} (log) is over {MAX_LOG_SPREAD}"
        return None, info
    return float(np.exp(params[0])), info
