"""The pin-hole camera of the reconstruction (paper section 4, eq 7 without its approximation).

Pixels: x right, y down, the centre of the top-left pixel is (0, 0). Camera space: metres,
x right, y down, z forward (OpenCV). A point (X, Y, Z) projects to
u = f X / Z + cx, v = f Y / Z + cy, with the focal length f in pixels and the principal point
(cx, cy), by default the image centre ((W - 1) / 2, (H - 1) / 2).
"""

from dataclasses import dataclass

import numpy as np

from ..errors import VidmocapError


@dataclass
class CameraSpec:
    """What the user knows of the camera; every field may be left out.

    focal_px: focal length in pixels; or focal_mm with sensor_width_mm (as Blender's clip camera
    stores it: the sensor width spans the larger image side, Blender's "auto" sensor fit);
    principal_point: (cx, cy) pixels, default the image centre. With no focal length at all the
    reconstruction estimates it from the clip.
    """
    focal_px: float = None
    focal_mm: float = None
    sensor_width_mm: float = None
    principal_point: tuple = None

    def focal_in_pixels(self, image_size):
        """The focal length in pixels for a W x H image, or None when it is unknown."""
        if self.focal_px is not None:
            if not np.isfinite(self.focal_px) or self.focal_px <= 0:
                raise VidmocapError(f"focal length {self.focal_px} px: must be a positive number")
            return float(self.focal_px)
        if self.focal_mm is None and self.sensor_width_mm is None:
            return None
        if self.focal_mm is None or self.sensor_width_mm is None:
            raise VidmocapError("a focal length in mm needs the sensor width in mm too "
                                "(--focal-mm F --sensor-mm S)")
        if not (self.focal_mm > 0 and self.sensor_width_mm > 0):
            raise VidmocapError(f"focal {self.focal_mm} mm on a {self.sensor_width_mm} mm sensor: "
                                "both must be positive")
        # f_px = f_mm * (pixels across the sensor's width) / sensor_width_mm
        return float(self.focal_mm) * max(image_size) / float(self.sensor_width_mm)

    def principal_point_px(self, image_size):
        """(2,) float64 pixels: the given principal point or the image centre."""
        if self.principal_point is not None:
            return np.asarray(self.principal_point, dtype=np.float64).reshape(2)
        w, h = image_size
        # the centre of a W x H image when pixel centres sit on integers from 0
        return np.array([(w - 1) / 2.0, (h - 1) / 2.0])


def pixel_rays(xy, focal_px, principal_point):
    """Unit viewing rays through pixels: xy (..., 2) -> (..., 3) float64, camera space.

    The ray through (u, v) is the direction ((u - cx) / f, (v - cy) / f, 1), normalised.
    """
    xy = np.asarray(xy, dtype=np.float64)
    direction = np.concatenate([(xy - principal_point) / focal_px, np.ones(xy.shape[:-1] + (1,))],
                               axis=-1)
    return direction / np.linalg.norm(direction, axis=-1, keepdims=True)


def project(xyz, focal_px, principal_point):
    """Camera-space points (..., 3) metres -> pixels (..., 2).

    u = f X / Z + cx, v = f Y / Z + cy.
    """
    xyz = np.asarray(xyz, dtype=np.float64)
    return focal_px * xyz[..., :2] / xyz[..., 2:3] + principal_point


def intrinsic_matrix(focal_px, principal_point):
    """The 3 x 3 camera matrix K = [[f, 0, cx], [0, f, cy], [0, 0, 1]] (float64)."""
    return np.array([[focal_px, 0.0, principal_point[0]],
                     [0.0, focal_px, principal_point[1]],
                     [0.0, 0.0, 1.0]])
