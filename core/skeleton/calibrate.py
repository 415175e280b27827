"""Camera calibration from the shoulders-chest key triangle (paper section 4, equations 6-11).

First frame: the pose (R, t) of the body's key triangle relative to the camera, from three line
correspondences (shoulder-shoulder, chest-shoulder_l, chest-shoulder_r) by the paper's Newton
iteration (eqs 6-9), seeded either by a closed-form three-point solution (OpenCV's solveP3P,
choosing among its up to four solutions with the left/right labels and an upright body) or, as
the paper leaves it, by an upright body facing the camera. Later frames: the key joints' depths
from the previous frame's by equations 10-11 (the triangle is rigid).

Body frame (as core.body.REST_POSE_UNIT): metres, X to the person's left, Z up, the person
faces -Y. Camera space: x right, y down, z forward. A pose maps body to camera: x = R X + t.
"""

import cv2
import numpy as np

from .camera import intrinsic_matrix, pixel_rays, project
from ..errors import VidmocapError
from ..body import KEY_TRIANGLE, REST_POSE_UNIT

# The key lines as pairs of rows of the key triangle (shoulder_l, shoulder_r, chest).
KEY_LINES = ((0, 1), (2, 0), (2, 1))


def key_triangle_model(clavicle_l_m, clavicle_r_m, shoulder_width_m):
    """The key triangle in the body frame: (3, 3) float64, rows shoulder_l, shoulder_r, chest.

    The chest is at the origin, the shoulders ``shoulder_width_m`` apart on a line parallel to
    the body's X, above the chest, each at its clavicle's length (metres) from it (a clavicle
    shorter than half the width is taken as half the width).
    """
    half = 0.5 * shoulder_width_m
    # the shoulders' height above the chest: sqrt(clavicle^2 - (width / 2)^2), both sides' mean
    rise = np.sqrt(max(0.5 * (clavicle_l_m ** 2 + clavicle_r_m ** 2) - half ** 2, 0.0))
    # the chest sits where the two clavicles meet: shift along X when they differ
    shift = (clavicle_r_m ** 2 - clavicle_l_m ** 2) / (4.0 * half) if half > 0 else 0.0
    return np.array([[half - shift, 0.0, rise], [-half - shift, 0.0, rise], [0.0, 0.0, 0.0]])


def table_shoulder_width(height_m):
    """Shoulder joint spacing of core.body's rest pose for a standing height, metres."""
    return height_m * (REST_POSE_UNIT["shoulder_l"][0] - REST_POSE_UNIT["shoulder_r"][0])


def check_key_triangle(xy_key, frame):
    """Raise VidmocapError when the image key triangle (3, 2) px is collinear or too small."""
    sides = [np.linalg.norm(xy_key[a] - xy_key[b]) for a, b in KEY_LINES]
    # twice the signed area = cross product of two sides
    area2 = abs(np.cross(xy_key[1] - xy_key[0], xy_key[2] - xy_key[0]))
    if max(sides) < 2.0:
        raise VidmocapError(f"frame {frame}: the key triangle ({', '.join(KEY_TRIANGLE)}) has "
                            f"zero size ({max(sides):.2f} px); cannot calibrate the camera")
    # height of the triangle over its longest side, as a fraction of that side
    if area2 / max(sides) ** 2 < 0.02:
        raise VidmocapError(f"frame {frame}: the key triangle ({', '.join(KEY_TRIANGLE)}) is "
                            "collinear in the image; cannot calibrate the camera")


def rotation_from_vector(w):
    """Rotation matrix (3, 3) of the rotation vector w = (Wx, Wy, Wz) (eq 6's parameters)."""
    return cv2.Rodrigues(np.asarray(w, dtype=np.float64).reshape(3, 1))[0]


def vector_from_rotation(rotation):
    return cv2.Rodrigues(np.asarray(rotation, dtype=np.float64))[0].ravel()


def _line_distances(params, model, xy_key, focal_px, principal_point):
    """The six E of eq 9: distances of the observed key-line end points to the projected lines.

    params = (Wx, Wy, Wz, Dx, Dy, Dz): rotation vector and translation (metres).
    """
    rotation = rotation_from_vector(params[:3])
    # eq 6: X' = R X_w; eq 7 (exact pin-hole): (u, v) = f (X' + D)_xy / (X' + D)_z + c
    uv = project(model @ rotation.T + params[3:], focal_px, principal_point)
    out = []
    for a, b in KEY_LINES:
        direction = uv[b] - uv[a]
        # eq 8 in normal form: n . (u, v) = d, n the unit normal of the projected line
        normal = np.array([-direction[1], direction[0]]) / max(np.linalg.norm(direction), 1e-12)
        d = normal @ uv[a]
        out.extend([normal @ xy_key[a] - d, normal @ xy_key[b] - d])
    return np.array(out)


def newton_line_pose(xy_key, model, focal_px, principal_point, rotation, translation, *,
                     iterations=30):
    """Eqs 6-9: refine the key triangle's pose by Newton steps on its three line correspondences.

    xy_key (3, 2) px; model (3, 3) m, body frame; rotation (3, 3), translation (3,) the seed.
    Each step solves J delta = -E (eq 9, two equations per line, six in all) for the change of
    (Wx, Wy, Wz, Dx, Dy, Dz), damped (Levenberg-Marquardt) so that no step increases the line
    distances; the partial derivatives are central differences.
    Returns (rotation (3, 3), translation (3,)).
    """
    params = np.concatenate([vector_from_rotation(rotation), np.asarray(translation, float)])
    residual = _line_distances(params, model, xy_key, focal_px, principal_point)
    damping = 1e-3
    for _ in range(iterations):
        steps = np.array([1e-6] * 3 + [1e-6 * max(1.0, abs(params[5]))] * 3)
        jacobian = np.empty((6, 6))
        for k in range(6):
            delta = np.zeros(6)
            delta[k] = steps[k]
            jacobian[:, k] = (_line_distances(params + delta, model, xy_key, focal_px,
                                              principal_point)
                              - _line_distances(params - delta, model, xy_key, focal_px,
                                                principal_point)) / (2 * steps[k])
        # eq 9: sum_k dE/dp_k * delta_p_k = -E, solved in the least-squares sense with a
        # Levenberg-Marquardt damping (a small key triangle makes depth and tilt nearly
        # interchangeable, and an undamped step can throw the triangle behind the camera)
        normal = jacobian.T @ jacobian
        gradient = jacobian.T @ residual
        while True:
            change = np.linalg.solve(normal + damping * np.diag(np.diag(normal) + 1e-12),
                                     -gradient)
            trial = params + change
            trial_residual = _line_distances(trial, model, xy_key, focal_px, principal_point)
            if trial[5] > 0 and trial_residual @ trial_residual <= residual @ residual:
                params, residual = trial, trial_residual
                damping = max(damping / 10.0, 1e-9)
                break
            damping *= 10.0
            if damping > 1e9:
                return rotation_from_vector(params[:3]), params[3:]
        if np.abs(change[:3]).max() < 1e-10 and np.abs(change[3:]).max() < 1e-10 * params[5]:
            break
    return rotation_from_vector(params[:3]), params[3:]


def facing_seed(xy_key, model, focal_px, principal_point):
    """The paper's seed: an upright body facing the camera (or turned away, as the left/right
    labels say) at the depth where its shoulder width matches the image. Returns (R, t)."""
    # facing the camera: body X (left) -> camera x, body Y -> camera z, body Z (up) -> camera -y
    rotation = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    if xy_key[0, 0] < xy_key[1, 0]:
        # the left shoulder is on the image's left: the back faces the camera (turn about up)
        rotation = rotation @ np.diag([-1.0, -1.0, 1.0])
    width_m = np.linalg.norm(model[0] - model[1])
    width_px = max(np.linalg.norm(xy_key[0] - xy_key[1]), 1e-6)
    # pin-hole: width_px = f * width_m / Z
    depth = focal_px * width_m / width_px
    ray = pixel_rays(xy_key[2], focal_px, principal_point)
    return rotation, ray * depth / ray[2]


def p3p_candidates(xy_key, model, focal_px, principal_point):
    """The closed-form three-point solutions as a list of (R (3, 3), t (3,)), in front only."""
    count, rvecs, tvecs = cv2.solveP3P(model.astype(np.float64), xy_key.astype(np.float64),
                                       intrinsic_matrix(focal_px, principal_point), None,
                                       flags=cv2.SOLVEPNP_AP3P)
    out = []
    for rvec, tvec in zip(rvecs[:count], tvecs[:count]):
        rotation = rotation_from_vector(rvec.ravel())
        translation = tvec.ravel()
        points = model @ rotation.T + translation
        # keep solutions in front of the camera that do reproduce the three pixels
        if points[:, 2].min() > 0.0 and np.abs(
                project(points, focal_px, principal_point) - xy_key).max() < 0.5:
            out.append((rotation, translation))
    return out


def upright_score(rotation):
    """How upright the body stands in the camera: body up (R e_z) against image up (-y)."""
    return -rotation[1, 2]


def calibrate_first_frame(xy_key, model, focal_px, principal_point, *, p3p_seed=True, frame=1):
    """Poses (R, t) of the key triangle on the first frame (eqs 6-9), most plausible first.

    With ``p3p_seed`` the Newton iteration starts from each of solveP3P's solutions (the labels
    are built in: every solution maps shoulder_l to the marked left shoulder), ordered by how
    upright the body stands; otherwise from ``facing_seed`` alone. Returns a list of (R, t).
    Raises VidmocapError for a degenerate triangle or one that calibrates behind the camera.
    """
    check_key_triangle(xy_key, frame)
    seeds = p3p_candidates(xy_key, model, focal_px, principal_point) if p3p_seed else []
    seeds = sorted(seeds, key=lambda pose: -upright_score(pose[0]))
    if not seeds:
        seeds = [facing_seed(xy_key, model, focal_px, principal_point)]
    poses = []
    for seed in seeds:
        rotation, translation = newton_line_pose(xy_key, model, focal_px, principal_point, *seed)
        depths = (model @ rotation.T + translation)[:, 2]
        if np.all(np.isfinite(depths)) and depths.min() > 0.0:
            poses.append((rotation, translation))
    if not poses:
        raise VidmocapError(f"frame {frame}: the key triangle calibrates behind the camera")
    return poses


def triangle_from_previous(rays, previous, sides, *, iterations=20):
    """Eqs 10-11: the key joints of frame n+1 from those of frame n.

    rays (3, 3): viewing directions of the three key joints with z = 1, i.e. ((U - cx) / f,
    (V - cy) / f, 1), so that P_i = Z_i * ray_i (eq 10); previous (3, 3): the key joints on
    frame n (m); sides (3,): the rigid side lengths for KEY_LINES (eq 11). Gauss-Newton on the
    three depths from frame n's. Returns ((3, 3) key joints m, rms side error m).
    """
    depth = previous[:, 2].copy()
    pairs = np.array(KEY_LINES)

    def side_error(depth):
        points = rays * depth[:, None]
        return np.linalg.norm(points[pairs[:, 0]] - points[pairs[:, 1]], axis=1) - sides

    # the best depths seen: the iteration may wander where the rays admit no exact triangle
    best, best_error = depth.copy(), np.sqrt(np.mean(side_error(depth) ** 2))
    for _ in range(iterations):
        points = rays * depth[:, None]
        diff = points[pairs[:, 0]] - points[pairs[:, 1]]
        length = np.linalg.norm(diff, axis=1)
        jacobian = np.zeros((3, 3))
        for k, (a, b) in enumerate(KEY_LINES):
            unit = diff[k] / max(length[k], 1e-12)
            jacobian[k, a] = unit @ rays[a]
            jacobian[k, b] = -unit @ rays[b]
        # eq 11: d(P_i, P_j) - L_ij = 0 for the three sides, linearised in the depths
        change = np.linalg.lstsq(jacobian, -(length - sides), rcond=1e-10)[0]
        depth = depth + np.clip(change, -0.5 * depth, 0.5 * depth)
        error = np.sqrt(np.mean(side_error(depth) ** 2))
        if error < best_error:
            best, best_error = depth.copy(), error
        if np.abs(change).max() < 1e-9:
            break
    return rays * best[:, None], float(best_error)


def triangle_candidates(xy_key, model, focal_px, principal_point):
    """All closed-form poses of the key triangle on one frame: list of (3, 3) camera-space
    joints."""
    return [model @ rotation.T + translation
            for rotation, translation in p3p_candidates(xy_key, model, focal_px, principal_point)]
