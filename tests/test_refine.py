"""core.skeleton.refine.ClipProblem: the refinement's residuals and their analytic Jacobian."""

import numpy as np
import pytest

from core.skeleton.camera import CameraSpec
from core.io.formats import Tracks
from core.sample.metrics import score_3d
from core.skeleton.reconstruct import SolveOptions
from core.skeleton.solve import solve
from core.skeleton.refine import (SIGMA_ACCEL_M_PER_S2, SIGMA_PX, ClipProblem, knee_hinge_sine,
                                  point_sigma_px)
from core.body import BONES, JOINT_INDEX, JOINTS
from core.sample import look_at_camera, project, walk_motion, world_to_camera

FOCAL = 900.0
CENTRE = (479.5, 269.5)


def _problem(frames, fps, rng, free_lengths=False, knee_hinge=False, cue=None, joint_cue=None):
    """A problem over ``frames`` frames whose joints sit 4-6 m in front of the camera."""
    xy = rng.uniform(100.0, 800.0, (frames, len(JOINTS), 2))
    lengths = {name: 0.3 for name, _h, _t in BONES}
    lengths["shoulder_width"] = 0.35
    problem = ClipProblem(xy, np.ones((frames, len(JOINTS))), FOCAL, CENTRE, lengths, 1.75,
                          free_lengths, fps=fps, knee_hinge=knee_hinge, cue=cue,
                          joint_cue=joint_cue)
    return problem


def _assert_jacobian_matches(problem, frames, rng):
    """The problem's analytic Jacobian at a random pose (5 m in front of the camera) against
    central differences: within 1e-4 relative to its largest entry."""
    xyz = rng.normal(0.0, 0.4, (frames, len(JOINTS), 3))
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


@pytest.mark.parametrize("free_lengths, knee_hinge", [(False, False), (True, False),
                                                     (True, True)])
def test_jacobian_matches_finite_differences(free_lengths, knee_hinge):
    """The analytic sparse Jacobian against central differences (step 1e-6) on a random
    problem of 5 frames at 60 fps: within 1e-4 relative to its largest entry."""
    rng = np.random.default_rng(2)
    problem = _problem(5, 60.0, rng, free_lengths=free_lengths, knee_hinge=knee_hinge)
    _assert_jacobian_matches(problem, 5, rng)


def test_model_depth_prior_jacobian_matches_finite_differences():
    """The model depth prior's rows (a cue on most bones, one missing, presence 0.5-1) against
    central differences, as above."""
    rng = np.random.default_rng(4)
    frames = 4
    depth = rng.uniform(-0.9, 0.9, (frames, len(JOINTS)))
    depth[:, JOINT_INDEX["wrist_l"]] = np.nan
    ray = rng.normal(0.0, 0.1, (frames, 3)) + [0.0, 0.0, 1.0]
    ray /= np.linalg.norm(ray, axis=1, keepdims=True)
    problem = _problem(frames, 30.0, rng, free_lengths=True, knee_hinge=True,
                       cue=(depth, rng.uniform(0.5, 1.0, frames), ray))
    assert problem.n_cue == frames * len(BONES)
    _assert_jacobian_matches(problem, frames, rng)


def test_joint_depth_prior_residuals_and_jacobian():
    """The joint depth prior's rows: each joint's depth behind the pelvis along the ray against
    the model's, / its scale, through the Cauchy loss (known answer on one joint), and the
    Jacobian against central differences as above (one joint without a depth)."""
    from core.skeleton.refine import JOINT_DEPTH_ROBUST, cauchy_residual
    rng = np.random.default_rng(6)
    frames = 4
    depth = rng.uniform(-0.9, 0.9, (frames, len(JOINTS)))
    behind = rng.uniform(-0.4, 0.4, (frames, len(JOINTS)))
    behind[:, JOINT_INDEX["ankle_r"]] = np.nan
    ray = rng.normal(0.0, 0.1, (frames, 3)) + [0.0, 0.0, 1.0]
    ray /= np.linalg.norm(ray, axis=1, keepdims=True)
    weight = rng.uniform(0.5, 1.0, frames)
    problem = _problem(frames, 30.0, rng, free_lengths=True, knee_hinge=True,
                       cue=(depth, weight, ray), joint_cue=(behind, 0.1))
    _assert_jacobian_matches(problem, frames, rng)
    xyz = rng.normal(0.0, 0.4, (frames, len(JOINTS), 3)) + [0.0, 0.0, 5.0]
    value, _slope = problem._joint_terms(xyz)
    wrist, pelvis = JOINT_INDEX["wrist_l"], JOINT_INDEX["pelvis"]
    raw = ((xyz[1, wrist] - xyz[1, pelvis]) @ ray[1] - behind[1, wrist]) * np.sqrt(weight[1]) / 0.1
    assert value[1, wrist] == pytest.approx(cauchy_residual(np.array([raw]),
                                                            JOINT_DEPTH_ROBUST)[0][0], rel=1e-12)
    # the pelvis (the origin) and a joint without the model's depth pull nothing
    assert np.all(value[:, pelvis] == 0.0) and np.all(value[:, JOINT_INDEX["ankle_r"]] == 0.0)


def test_knee_hinge_sine_is_the_shins_angle_out_of_the_hinge_plane():
    """Hips along x, the thigh straight down -z from the left hip, the hinge plane the y-z plane
    through it: a shin bent forwards in that plane gives 0, one turned 20 degrees towards the
    left hip's side gives sin 20 degrees (and the right hip's side its negative)."""
    hip_l, hip_r = np.array([0.1, 0.0, 1.0]), np.array([-0.1, 0.0, 1.0])
    knee = hip_l + [0.0, 0.0, -0.45]
    bent = knee + 0.45 * np.array([0.0, np.sin(0.6), -np.cos(0.6)])
    assert knee_hinge_sine(hip_l, hip_r, hip_l, knee, bent) == pytest.approx(0.0, abs=1e-12)
    angle = np.radians(20.0)
    out = knee + 0.45 * np.array([np.sin(angle), 0.0, -np.cos(angle)])
    inwards = knee + 0.45 * np.array([-np.sin(angle), 0.0, -np.cos(angle)])
    assert knee_hinge_sine(hip_l, hip_r, hip_l, knee, out) == pytest.approx(np.sin(angle))
    assert knee_hinge_sine(hip_l, hip_r, hip_l, knee, inwards) == pytest.approx(-np.sin(angle))


def test_knee_hinge_keeps_noisy_shins_in_their_hinge_plane():
    """A seeded synthetic walk (hinged knees: mean |sine| out of the hinge plane 0.005) seen at
    45 degrees from 6 m, 2 px of seeded noise: without the refinement's knee hinge the solved
    shins leave it by a mean sine of 0.18 (mpjpe 55 mm), with it by 0.08 (48 mm)."""
    world = walk_motion(60, fps=30.0, height_m=1.75, speed_mps=1.0, heading_deg=45.0, seed=3)
    camera = look_at_camera((0.0, -6.0, 1.3), (0.0, 0.0, 0.9), focal_px=FOCAL,
                            image_size=(960, 540))
    xy = project(world, camera) + np.random.default_rng(1).normal(0.0, 2.0, (60, 16, 2))
    tracks = Tracks((960, 540), 30.0, np.arange(1, 61), xy, np.ones((60, 16)))
    truth = world_to_camera(world, camera)

    def out_of_plane(xyz):
        return np.mean([np.abs(knee_hinge_sine(*(xyz[:, JOINT_INDEX[j]] for j in (
            "hip_l", "hip_r", f"hip_{s}", f"knee_{s}", f"ankle_{s}")))) for s in "lr"])

    assert out_of_plane(truth) < 0.01
    results = {hinge: solve(tracks, camera=CameraSpec(focal_px=FOCAL), height_m=1.75,
                            options=SolveOptions(refine_knee_hinge=hinge)).xyz
               for hinge in (False, True)}
    assert out_of_plane(results[False]) > 0.15
    assert out_of_plane(results[True]) < 0.1
    assert (score_3d(results[True], truth)["mpjpe_mm"]
            < score_3d(results[False], truth)["mpjpe_mm"] - 4.0)


def test_point_sigma_px_is_the_stated_share_of_the_torso_never_under_the_floor(rng):
    """Known answer: a neck-to-pelvis length of 100 px on every frame but two (the median
    ignores them) and a point error of 0.05 give 5 px; exact tracks and a tiny share keep
    SIGMA_PX."""
    xy = rng.uniform(0, 400, (9, 16, 2))
    xy[:, JOINT_INDEX["pelvis"]] = xy[:, JOINT_INDEX["neck"]] + [0.0, 100.0]
    xy[:2, JOINT_INDEX["pelvis"]] += [0.0, 300.0]
    assert point_sigma_px(xy, 0.05) == pytest.approx(5.0)
    assert point_sigma_px(xy, None) == SIGMA_PX
    assert point_sigma_px(xy, 0.01) == SIGMA_PX


def test_the_points_scale_divides_the_reprojection_residuals():
    """The same frames 3 px off weigh their reprojection residuals by 1 / sigma_px."""
    frames = 4
    xyz = np.zeros((frames, len(JOINTS), 3))
    xyz[..., 0] = np.linspace(-0.3, 0.3, len(JOINTS))
    xyz[..., 2] = 3.0
    xy = 500.0 * xyz[..., :2] / xyz[..., 2:3] + 320.0 + 3.0
    lengths = {name: 0.3 for name, _h, _t in BONES}
    lengths["shoulder_width"] = 0.35
    common = dict(xy=xy, confidence=np.ones((frames, len(JOINTS))), focal_px=500.0,
                  principal_point=(320.0, 320.0), start_lengths=lengths, height_m=1.75,
                  free_lengths=False, robust_reprojection=False)
    plain = ClipProblem(**common)._reprojection(xyz)
    loose = ClipProblem(**common, sigma_px=6.0)._reprojection(xyz)
    np.testing.assert_allclose(plain, -3.0 / SIGMA_PX)
    np.testing.assert_allclose(loose, -0.5)
