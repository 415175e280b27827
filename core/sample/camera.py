"""A pin-hole camera for synthetic clips: placement by look-at, world -> camera -> pixels.

World: metres, Z up. Camera (OpenCV): x right, y down, z forward. Pixels: x right, y down, the
centre of the top-left pixel is (0, 0), so the principal point of a W x H image is
((W - 1) / 2, (H - 1) / 2). A camera is a plain dict (see ``look_at_camera``).
"""

import math

import numpy as np

SENSOR_WIDTH_MM = 36.0  # Blender's default sensor width


def look_at_camera(eye, target, *, focal_px, image_size, world_up=(0.0, 0.0, 1.0)):
    """A camera at ``eye`` looking at ``target`` (world metres), level (no roll).

    Returns {"R_world_to_cam": (3, 3), "t_world_to_cam": (3,), "focal_px": float,
    "principal_point": (2,), "image_size": (W, H), "world_up": (3,), "focal_mm": float,
    "sensor_width_mm": float}, arrays float64, so that x_cam = R x_world + t.
    """
    eye = np.asarray(eye, dtype=np.float64)
    up = np.asarray(world_up, dtype=np.float64)
    forward = np.asarray(target, dtype=np.float64) - eye
    forward /= np.linalg.norm(forward)
    # camera x (right) = forward x up; camera y (down) = forward x right
    right = np.cross(forward, up)
    norm = np.linalg.norm(right)
    if norm < 1e-9:
        raise ValueError("look_at_camera: the view direction is parallel to world_up")
    right /= norm
    down = np.cross(forward, right)
    rotation = np.stack([right, down, forward])
    w, h = int(image_size[0]), int(image_size[1])
    return {
        "R_world_to_cam": rotation,
        # t = -R eye, so the eye maps to the camera origin
        "t_world_to_cam": -rotation @ eye,
        "focal_px": float(focal_px),
        "principal_point": np.array([(w - 1) / 2.0, (h - 1) / 2.0]),
        "image_size": (w, h),
        "world_up": up,
        # f_mm = f_px * sensor_width_mm / W (Blender's sensor fit "horizontal")
        "focal_mm": float(focal_px) * SENSOR_WIDTH_MM / w,
        "sensor_width_mm": SENSOR_WIDTH_MM,
    }


def world_to_camera(xyz_world, camera):
    """(..., 3) world metres -> (..., 3) camera metres: x_cam = R x_world + t."""
    xyz = np.asarray(xyz_world, dtype=np.float64)
    return xyz @ camera["R_world_to_cam"].T + camera["t_world_to_cam"]


def project_camera(xyz_cam, camera):
    """(..., 3) camera metres -> (..., 2) pixels: u = f x / z + cx, v = f y / z + cy."""
    xyz = np.asarray(xyz_cam, dtype=np.float64)
    f = camera["focal_px"]
    return f * xyz[..., :2] / xyz[..., 2:3] + camera["principal_point"]


def project(xyz_world, camera):
    """(..., 3) world metres -> (..., 2) pixels through ``camera``."""
    return project_camera(world_to_camera(xyz_world, camera), camera)


def camera_to_json(camera):
    """The camera as gt.json stores it (lists of floats)."""
    return {
        "focal_px": float(camera["focal_px"]),
        "focal_mm": float(camera["focal_mm"]),
        "sensor_width_mm": float(camera["sensor_width_mm"]),
        "principal_point": [float(v) for v in camera["principal_point"]],
        "R_world_to_cam": np.round(camera["R_world_to_cam"], 9).tolist(),
        "t_world_to_cam": np.round(camera["t_world_to_cam"], 9).tolist(),
        "world_up": [float(v) for v in camera["world_up"]],
    }


def panning_cameras(camera, targets_xy):
    """One camera per frame turning about the vertical through ``camera``'s eye (a pan).

    camera: a look_at_camera dict (its eye, pitch, focal length and image size are kept);
    targets_xy: (F, 2) world metres, the point each frame's camera turns to face (yaw only).
    Returns a list of F look_at_camera dicts.
    """
    rotation = camera["R_world_to_cam"]
    eye = -rotation.T @ camera["t_world_to_cam"]
    forward = rotation[2]
    # pitch: the angle of the view direction above the horizontal, kept in every frame
    pitch = math.atan2(forward[2], math.hypot(forward[0], forward[1]))
    out = []
    for target in np.asarray(targets_xy, dtype=np.float64):
        towards = target - eye[:2]
        towards /= np.linalg.norm(towards)
        direction = np.array([math.cos(pitch) * towards[0], math.cos(pitch) * towards[1],
                              math.sin(pitch)])
        out.append(look_at_camera(eye, eye + direction, focal_px=camera["focal_px"],
                                  image_size=camera["image_size"], world_up=camera["world_up"]))
    return out
