"""core.refine.ClipProblem: the refinement's residuals and their analytic Jacobian."""

import numpy as np
import pytest

from core.refine import SIGMA_ACCEL_M_PER_S2, ClipProblem
from core.skeleton import BONES, JOINTS

FOCAL = 900.0
CENTRE = (479.5, 269.5)


def _problem(frames, fps, rng, free_lengths=False):
    """A problem over ``frames`` frames whose joints sit 4-6 m in front of the camera."""
    xy = rng.uniform(100.0, 800.0, (frames, len(JOINTS), 2))
    lengths = {name: 0.3 for name, _h, _t in BONES}
    lengths["shoulder_width"] = 0.35
    problem = ClipProblem(xy, np.ones((frames, len(JOINTS))), FOCAL, CENTRE, lengths, 1.75,
                          free_lengths, fps=fps)
    return problem


@pytest.mark.parametrize("fps", [24.0, 30.0, 60.0])
def test_smooth_motion_residual_is_an_acceleration_in_m_per_s2(fps):
    """Every joint accelerates at 2 m/s^2 along x: the smooth-motion residuals are
    2 / SIGMA_ACCEL_M_PER_S2 whatever the frame rate (second difference a dt^2, dt = 1 / fps)."""
    rng = np.random.default_rng(1)
    frames = 12
    problem = _problem(frames, fps, rng)
    t = np.arange(frames) / fps
    xyz = np.zeros((frames, len(JOINTS), 3))
    xyz[..., 0] = 0.5 * 2.0 * t[:, None] ** 2
    xyz[..., 2] = rng.uniform(4.0, 6.0, len(JOINTS))
    residuals = problem.residuals(xyz.ravel())
    accel = residuals[problem.n_reproj + problem.n_bone:][:problem.n_accel]
    accel = accel.reshape(frames - 2, len(JOINTS), 3)
    assert accel[..., 0] == pytest.approx(2.0 / SIGMA_ACCEL_M_PER_S2, rel=1e-9)
    assert np.abs(accel[..., 1:]).max() < 1e-9


@pytest.mark.parametrize("free_lengths", [False, True])
def test_jacobian_matches_finite_differences(free_lengths):
    """The analytic sparse Jacobian against central differences (step 1e-6) on a random
    problem of 5 frames at 60 fps: within 1e-4 relative to its largest entry."""
    rng = np.random.default_rng(2)
    problem = _problem(5, 60.0, rng, free_lengths=free_lengths)
    xyz = rng.normal(0.0, 0.4, (5, len(JOINTS), 3))
    xyz[..., 2] += 5.0
    params = np.concatenate([xyz.ravel(), rng.normal(0.0, 0.05,
                                                     problem.n_params - problem.n_points)])
    analytic = problem.jacobian(params).toarray()
    numeric = np.empty_like(analytic)
    step = 1e-6
    for k in range(problem.n_params):
        shift = np.zeros(problem.n_params)
        shift[k] = step
        numeric[:, k] = (problem.residuals(params + shift)
                         - problem.residuals(params - shift)) / (2 * step)
    assert np.abs(analytic - numeric).max() < 1e-4 * np.abs(numeric).max()
