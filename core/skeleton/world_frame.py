"""The world frame of a reconstructed clip: Z up, the floor at Z = 0 under the feet.

Up is the body's mean spine direction (pelvis to neck) over the clip; the floor lies one ankle
height (0.039 of the standing height, core.body.REST_POSE_UNIT) below the lowest ankles;
world X is the camera's x laid flat, the origin under the pelvis on the first frame.
A camera-space point p maps to the world as R_cam_to_world p + t_cam_to_world.
"""

import numpy as np

from ..body import JOINT_INDEX, REST_POSE_UNIT

# share of the ankles' heights taken as "on the floor" (robust to a few bad frames)
FLOOR_QUANTILE = 0.02


def world_frame(xyz, *, height_m):
    """{"R_cam_to_world": 3x3 list, "t_cam_to_world": 3 list} for joints xyz (F, 16, 3) m."""
    spine = xyz[:, JOINT_INDEX["neck"]] - xyz[:, JOINT_INDEX["pelvis"]]
    up = (spine / np.maximum(np.linalg.norm(spine, axis=1, keepdims=True), 1e-12)).mean(axis=0)
    up /= np.linalg.norm(up)
    # world X: the camera's x axis with its component along up removed
    right = np.array([1.0, 0.0, 0.0]) - up[0] * up
    right /= np.linalg.norm(right)
    rotation = np.stack([right, np.cross(up, right), up])
    ankles = xyz[:, [JOINT_INDEX["ankle_l"], JOINT_INDEX["ankle_r"]]].reshape(-1, 3)
    floor = np.quantile(ankles @ up, FLOOR_QUANTILE) - REST_POSE_UNIT["ankle_l"][2] * height_m
    origin = rotation @ xyz[0, JOINT_INDEX["pelvis"]]
    translation = np.array([-origin[0], -origin[1], -floor])
    return {"R_cam_to_world": np.round(rotation, 9).tolist(),
            "t_cam_to_world": np.round(translation, 6).tolist()}
