"""core.skeleton.camera: intrinsics from mm or px, the principal point, rays and projection."""

import numpy as np
import pytest

from core.skeleton.camera import CameraSpec, pixel_rays, project
from core.errors import VidmocapError


def test_focal_from_millimetres_spans_the_larger_side():
    # 35 mm on Blender's 36 mm sensor across 960 px: 35 * 960 / 36 px
    assert CameraSpec(focal_mm=35.0, sensor_width_mm=36.0).focal_in_pixels((960, 540)) == \
        pytest.approx(933.3333333)
    assert CameraSpec(focal_mm=50.0, sensor_width_mm=36.0).focal_in_pixels((540, 960)) == \
        pytest.approx(50.0 * 960 / 36.0)


def test_focal_in_pixels_and_unknown():
    assert CameraSpec(focal_px=800.0).focal_in_pixels((640, 480)) == 800.0
    assert CameraSpec().focal_in_pixels((640, 480)) is None


def test_principal_point_defaults_to_the_centre():
    assert CameraSpec().principal_point_px((960, 540)) == pytest.approx([479.5, 269.5])
    assert CameraSpec(principal_point=(400, 300)).principal_point_px((960, 540)) == \
        pytest.approx([400, 300])


@pytest.mark.parametrize("spec", [CameraSpec(focal_mm=35.0), CameraSpec(sensor_width_mm=36.0),
                                  CameraSpec(focal_px=-5.0),
                                  CameraSpec(focal_mm=0.0, sensor_width_mm=36.0)])
def test_bad_camera_is_one_line_error(spec):
    with pytest.raises(VidmocapError) as err:
        spec.focal_in_pixels((960, 540))
    assert "\n" not in str(err.value)


def test_rays_and_projection_round_trip(rng):
    points = rng.uniform([-1, -1, 2], [1, 1, 6], size=(50, 3))
    pp = np.array([479.5, 269.5])
    xy = project(points, 900.0, pp)
    rays = pixel_rays(xy, 900.0, pp)
    assert np.linalg.norm(rays, axis=1) == pytest.approx(np.ones(50))
    # each point lies on its pixel's ray
    unit = points / np.linalg.norm(points, axis=1, keepdims=True)
    assert np.abs(rays - unit).max() < 1e-12
