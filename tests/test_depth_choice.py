"""Centre to fringe hypotheses (core.skeleton.depth_choice) and the key triangle's shape from the image."""

import numpy as np
import pytest

from core.skeleton import depth_choice
from core.skeleton import bone_lengths
from core.skeleton.bone_lengths import key_triangle_shape, table_lengths
from core.skeleton.key_triangle import KEY_INDEX, body_axes
from core.skeleton.reconstruct import (FOREARM_TURN, _group_unary, forearm_turn_out, group_step_cost,
                             hinge_twist)
from core.body import JOINT_INDEX
from core.sample import look_at_camera, project, run_motion, walk_motion, wave_motion
from core.sample.camera import world_to_camera
from core.skeleton.model_depth import relative_depths


def _states_and_truth(known, limb):
    """A limb's depth-choice states (F, S, 2, 3) and the state (F,) that is the truth, which
    must be among them; limb: [(joint, parent, true points (F, 3) m, bone length m)] x 2."""
    chain = [(joint, parent) for joint, parent, _p, _l in limb]
    states, _shortfall = depth_choice.group_states(
        {joint: _unit(points) for joint, _q, points, _l in limb}, known, chain,
        {joint: length for joint, _q, _p, length in limb})
    true = np.stack([points for _j, _q, points, _l in limb], axis=1)
    error = np.linalg.norm(states - true[:, None], axis=3).max(axis=2)
    truth = error.argmin(axis=1)
    assert error[np.arange(len(true)), truth].max() < 1e-6
    return states, truth


def _unit(v):
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def test_in_plane_choice_keeps_a_bone_across_the_view():
    """A 0.4 m bone lying across the view 5 m away, its length taken 2 % too long: near and far
    throw the child ~8 cm towards and away from the camera; the in-plane choice stays on the
    ray beside its parent, with the length it lacks as its shortfall."""
    parent = np.array([[0.0, 0.0, 5.0]])
    child = np.array([[0.4, 0.0, 5.0]])
    rays = {"elbow": _unit(child)}
    length = 0.408
    states, shortfall = depth_choice.group_states(rays, {"shoulder": parent},
                                                  [("elbow", "shoulder")], {"elbow": length},
                                                  in_plane=True)
    assert states.shape == (1, 3, 1, 3)
    near, far, across = states[0, :, 0]
    assert near[2] < 4.95 and far[2] > 5.05
    assert np.linalg.norm(near - parent[0]) == pytest.approx(length)
    assert np.linalg.norm(far - parent[0]) == pytest.approx(length)
    assert np.linalg.norm(across - child[0]) < 0.04
    assert np.linalg.norm(np.cross(across, rays["elbow"][0])) < 1e-12  # on the ray
    distance = np.linalg.norm(across - parent[0])
    assert shortfall[0] == pytest.approx([0.0, 0.0, ((length - distance) / length) ** 2])
    # a chain of two: 3 x 3 states, the shortfall adds over the chain
    rays["wrist"] = _unit(np.array([[0.7, 0.0, 5.0]]))
    states, shortfall = depth_choice.group_states(
        rays, {"shoulder": parent}, [("elbow", "shoulder"), ("wrist", "elbow")],
        {"elbow": length, "wrist": 0.3}, in_plane=True)
    assert states.shape == (1, 9, 2, 3)
    # state 3 * elbow's choice + wrist's: near/far choices never fall short
    across_any = np.array([2 in (s // 3, s % 3) for s in range(9)])
    assert not shortfall[0, ~across_any].any()
    elbow, wrist = states[0, 8]
    assert shortfall[0, 8] == pytest.approx(
        ((length - np.linalg.norm(elbow - parent[0])) / length) ** 2
        + ((0.3 - np.linalg.norm(wrist - elbow)) / 0.3) ** 2)
    without, nothing = depth_choice.group_states(
        rays, {"shoulder": parent}, [("elbow", "shoulder"), ("wrist", "elbow")],
        {"elbow": length, "wrist": 0.3})
    assert without.shape == (1, 4, 2, 3) and not nothing.any()


@pytest.mark.parametrize("heading_deg", [0.0, 90.0])
@pytest.mark.parametrize("rise_share", [1.0, 0.6])
def test_key_triangle_rise_is_measured_from_any_side(heading_deg, rise_share):
    """A walker whose shoulders sit ``rise_share`` of the table's rise above the chest, seen
    from the front and from the side: the rise comes back within 2 %; the width is the body's
    from the front, the table's width-to-rise ratio from the side."""
    height = 1.75
    world = walk_motion(60, fps=30.0, height_m=height, speed_mps=1.0, heading_deg=heading_deg,
                        seed=2)
    table_rise = (0.818 - 0.720) * height
    for joint in ("shoulder_l", "shoulder_r"):
        world[:, JOINT_INDEX[joint], 2] -= (1.0 - rise_share) * table_rise
    camera = look_at_camera((0.0, -6.0, 1.3), (0.0, 0.0, 0.9), focal_px=900.0,
                            image_size=(960, 540))
    table = table_lengths(height)
    clavicle, width = key_triangle_shape(project(world, camera), table, 0.95)
    rise = np.sqrt(clavicle ** 2 - 0.25 * width ** 2)
    assert rise == pytest.approx(rise_share * table_rise, rel=0.02)
    table_width = table["shoulder_width"]
    if heading_deg == 0.0:
        assert width == pytest.approx(table_width, rel=0.03)
    else:
        assert width / rise == pytest.approx(table_width / table_rise, rel=0.01)


def _rotate_about(points, centre, axis, angle):
    """points (F, K, 3) turned by ``angle`` (F,) rad about the line through centre (F, 3) along
    the unit axis (3,) (Rodrigues)."""
    v = points - centre[:, None]
    cos, sin = np.cos(angle)[:, None, None], np.sin(angle)[:, None, None]
    return (centre[:, None] + v * cos + np.cross(axis, v) * sin
            + axis * (v @ axis)[..., None] * (1.0 - cos))


def _bent_walker(lean_deg, fold_deg):
    """A walker facing the camera 6 m away that bends towards it on frames 15-54 of 60: the trunk
    above the pelvis leans ``lean_deg`` forwards, and the shoulders, neck and head fold
    ``fold_deg`` further about the chest. Returns (image joints (60, 16, 2) px, the model's
    relative depth of the spine taken from the true body (60,), the upright rise m, the
    upright width over rise, the table's lengths, the bent frames (60,) bool)."""
    height = 1.75
    world = walk_motion(60, fps=30.0, height_m=height, speed_mps=0.3, heading_deg=0.0, seed=3)
    camera = look_at_camera((0.0, -6.0, 1.3), (0.0, 0.0, 0.9), focal_px=900.0,
                            image_size=(960, 540))
    upper = [JOINT_INDEX[j] for j in ("chest", "neck", "head_top", "shoulder_l", "shoulder_r",
                                       "elbow_l", "elbow_r", "wrist_l", "wrist_r")]
    bent = (np.arange(60) >= 15) & (np.arange(60) < 55)
    lean, fold = (np.where(bent, np.radians(angle), 0.0) for angle in (lean_deg, fold_deg))
    axis = np.array([1.0, 0.0, 0.0])  # the body's left (it faces the camera, along -y)
    shoulders = 0.5 * (world[0, JOINT_INDEX["shoulder_l"]] + world[0, JOINT_INDEX["shoulder_r"]])
    rise = np.linalg.norm(shoulders - world[0, JOINT_INDEX["chest"]])
    ratio = np.linalg.norm(world[0, JOINT_INDEX["shoulder_l"]]
                           - world[0, JOINT_INDEX["shoulder_r"]]) / rise
    moved = world.copy()
    moved[:, upper] = _rotate_about(world[:, upper], world[:, JOINT_INDEX["pelvis"]], axis, lean)
    moved[:, upper[1:]] = _rotate_about(moved[:, upper[1:]], moved[:, JOINT_INDEX["chest"]],
                                        axis, fold)
    spine_depth = relative_depths(world_to_camera(moved, camera))[:, JOINT_INDEX["pelvis"]]
    return project(moved, camera), spine_depth, rise, ratio, table_lengths(height), bent


def _shape_of(xy, table, **kwargs):
    clavicle, width = key_triangle_shape(xy, table, 0.95, **kwargs)
    rise = np.sqrt(clavicle ** 2 - 0.25 * width ** 2)
    return rise, width / rise


def test_key_triangle_is_measured_where_the_model_has_the_spine_across_the_view():
    """Hunched (_bent_walker: a lean of 25 degrees, the shoulders folding 35 more), the image's
    rise over the spine and width over rise on the bent frames are a hunch's, the trunk still
    seen broadside enough to measure: from every frame the rise comes out more than 10 % short
    and width over rise a third too large. On the quarter of the frames where the model's
    3D (here the true body's) has the spine nearest the image plane they come back within 2 and
    3 %."""
    xy, spine_depth, true_rise, true_ratio, table, bent = _bent_walker(25.0, 35.0)
    assert np.abs(spine_depth[bent]).min() > 0.5  # the hunch leans the spine out of the plane
    rise, ratio = _shape_of(xy, table)
    assert rise < 0.9 * true_rise and ratio > 1.33 * true_ratio
    rise, ratio = _shape_of(xy, table, spine_depth=spine_depth)
    assert rise == pytest.approx(true_rise, rel=0.02)
    assert ratio == pytest.approx(true_ratio, rel=0.03)


def test_a_trunk_seen_end_on_does_not_measure_the_key_triangle(monkeypatch):
    """Bowed towards the camera (_bent_walker: the trunk leans 75 degrees, rigid), the bent
    frames' image trunk is under BROADSIDE_SHARE of its upright length and their rise is
    foreshortened against the width: measured on every frame, width over rise comes out more
    than twice the body's; on the frames that see the trunk broadside, with or without the
    model's 3D, within 3 %."""
    xy, spine_depth, true_rise, true_ratio, table, bent = _bent_walker(75.0, 0.0)
    for kwargs in ({}, {"spine_depth": spine_depth}):
        rise, ratio = _shape_of(xy, table, **kwargs)
        assert rise == pytest.approx(true_rise, rel=0.02)
        assert ratio == pytest.approx(true_ratio, rel=0.03)
    monkeypatch.setattr(bone_lengths, "BROADSIDE_SHARE", 0.0)
    assert _shape_of(xy, table)[1] > 2.0 * true_ratio


def test_leg_abduction_limit_rejects_a_leg_swung_out_to_the_side():
    """A right knee driven up 75-90 degrees forwards (seeded), seen from the body's front left
    3 m away: its mirror image on the rays (knee and ankle on their other intersections)
    swings the leg more than 46 degrees out to the side; the abduction limit adds at least 0.5
    to the mirror's cost on every frame and nothing to the true leg's, which costs nothing,
    and the clip-wide choice keeps the truth on every frame."""
    rng = np.random.default_rng(20261214)
    frames = 20
    left = np.tile(_unit([0.5 ** 0.5, 0.0, -(0.5 ** 0.5)]), (frames, 1))
    up = np.tile([0.0, -1.0, 0.0], (frames, 1))
    ahead = np.cross(left, up)  # towards the camera's side: (-0.71, 0, -0.71)
    pelvis = np.tile([0.0, 0.0, 3.0], (frames, 1))
    known = {"hip_l": pelvis + 0.1 * left, "hip_r": pelvis - 0.1 * left}
    lift = np.radians(75.0 + 15.0 * np.sort(rng.random(frames)))[:, None]
    bend = np.radians(rng.uniform(0.0, 10.0, frames))[:, None]
    knee = known["hip_r"] + 0.42 * (np.sin(lift) * ahead - np.cos(lift) * up)
    ankle = knee + 0.40 * (np.sin(lift - bend) * ahead - np.cos(lift - bend) * up)
    chain = [("knee_r", "hip_r"), ("ankle_r", "knee_r")]
    states, _shortfall = depth_choice.group_states(
        {"knee_r": _unit(knee), "ankle_r": _unit(ankle)}, known, chain,
        {"knee_r": 0.42, "ankle_r": 0.40})
    error = np.linalg.norm(states - np.stack([knee, ankle], axis=1)[:, None], axis=3).max(axis=2)
    truth = error.argmin(axis=1)
    assert error[np.arange(frames), truth].max() < 1e-6
    mirror = 3 - truth  # both joints on their other intersection
    leg = states[np.arange(frames), mirror, 1] - known["hip_r"]
    outwards = np.einsum("fi,fi->f", _unit(leg), -left)
    assert outwards.min() > 0.72

    with_limit = _group_unary("leg_r", states, known, left, up, leg_abduction=True)
    without = _group_unary("leg_r", states, known, left, up, leg_abduction=False)
    assert not with_limit[np.arange(frames), truth].any()
    assert (with_limit - without)[np.arange(frames), mirror].min() > 0.5
    path, _cost = depth_choice.viterbi_second_order(states, with_limit, accel_sigma_m=0.03,
                                                    origin=known["hip_r"])
    np.testing.assert_array_equal(path, truth)


def test_knee_hinge_limit_rejects_a_shin_twisted_out_of_its_plane():
    """A left knee bent 70-100 degrees (seeded) under a hanging thigh, seen from the body's
    front left 3 m away: the ankle's other intersection points the shin out to the side, ~60
    degrees out of the knee's hinge plane (hinge_twist), though the foot stays within the
    abduction limit; the knee-hinge limit adds at least 0.5 to that state's cost on every
    frame and nothing to the true leg's."""
    # hinge_twist: 0 in the plane of the first segment and its forward, sin(angle) out of it
    first = np.array([[0.0, -1.0, 0.0]] * 2)
    second = np.array([[1.0, 0.0, 0.0], [np.cos(0.7), 0.0, np.sin(0.7)]])
    across = np.array([[0.0, 0.2, 1.0]] * 2)
    np.testing.assert_allclose(hinge_twist(first, second, across), [0.0, np.sin(0.7)])

    rng = np.random.default_rng(20261215)
    frames = 20
    left = np.tile(_unit([0.5 ** 0.5, 0.0, -(0.5 ** 0.5)]), (frames, 1))
    up = np.tile([0.0, -1.0, 0.0], (frames, 1))
    ahead = np.cross(left, up)
    pelvis = np.tile([0.0, 0.0, 3.0], (frames, 1))
    known = {"hip_l": pelvis + 0.1 * left, "hip_r": pelvis - 0.1 * left}
    bend = np.radians(70.0 + 30.0 * np.sort(rng.random(frames)))[:, None]
    knee = known["hip_l"] - 0.42 * up
    ankle = knee + 0.40 * (-np.sin(bend) * ahead - np.cos(bend) * up)
    states, truth = _states_and_truth(known, [("knee_l", "hip_l", knee, 0.42),
                                              ("ankle_l", "knee_l", ankle, 0.40)])
    twisted = truth ^ 1  # the same knee, the ankle on its other intersection
    shin = states[np.arange(frames), twisted, 1] - states[np.arange(frames), twisted, 0]
    assert hinge_twist(knee - known["hip_l"], shin, left).min() > 0.8

    with_limit = _group_unary("leg_l", states, known, left, up, knee_hinge=True)
    without = _group_unary("leg_l", states, known, left, up, knee_hinge=False)
    assert not with_limit[np.arange(frames), truth].any()
    assert (with_limit - without)[np.arange(frames), twisted].min() > 0.5


def test_forearm_turn_limit_rejects_a_hand_swung_out_to_the_side():
    """A runner's right arm seen from the body's front left (the far arm, the body's left turned
    20 degrees from the camera) 4 m away: upper arm hanging 0-15 degrees behind, elbow bent 90,
    the forearm forwards and 25-35 degrees across the front of the body (seeded). The wrist's other intersection swings the hand out to the side
    (forearm_turn_out > 0.75), which the elbow limits allow; the forearm-turn limit charges it
    on every frame and nothing to the true arm, and the seeded synthetic walks, runs and waves
    never reach the limit."""
    # forearm_turn_out: 1 straight out from a hanging upper arm, 0 forwards, ~0 above a raised one
    down, out, ahead = [0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]
    upper = np.array([down, down, out])
    fore = np.array([out, ahead, [0.0, 0.0, 1.0]])
    np.testing.assert_allclose(forearm_turn_out(upper, fore, np.array([out] * 3)), [1.0, 0.0, 0.0],
                               atol=1e-12)
    for motion in (walk_motion, run_motion, wave_motion):
        for seed in (1, 2, 3):
            world = motion(90, fps=30.0, height_m=1.7, seed=seed)
            left, _up = body_axes(world[:, KEY_INDEX])
            for side, outwards in (("l", left), ("r", -left)):
                shoulder, elbow, wrist = (world[:, JOINT_INDEX[f"{j}_{side}"]]
                                          for j in ("shoulder", "elbow", "wrist"))
                assert forearm_turn_out(elbow - shoulder, wrist - elbow, outwards).max() \
                    < FOREARM_TURN

    rng = np.random.default_rng(20261216)
    frames = 20
    # camera space (x right, y down, z forwards): the body's left faces the camera, turned
    # 20 degrees towards it
    left = np.tile([np.sin(np.radians(20.0)), 0.0, -np.cos(np.radians(20.0))], (frames, 1))
    up = np.tile([0.0, -1.0, 0.0], (frames, 1))
    ahead = np.cross(left, up)
    chest = np.tile([0.0, 0.0, 4.0], (frames, 1))
    known = {"shoulder_r": chest - 0.18 * left + 0.1 * up, "chest": chest}
    back = np.radians(rng.uniform(0.0, 15.0, frames))[:, None]
    across = np.radians(rng.uniform(25.0, 35.0, frames))[:, None]
    elbow = known["shoulder_r"] + 0.28 * (-np.cos(back) * up - np.sin(back) * ahead)
    # the forearm forwards and in front of the body (towards its left, the camera)
    wrist = elbow + 0.25 * (np.cos(across) * ahead + np.sin(across) * left)
    states, truth = _states_and_truth(known, [("elbow_r", "shoulder_r", elbow, 0.28),
                                              ("wrist_r", "elbow_r", wrist, 0.25)])
    swung = truth ^ 1  # the same elbow, the wrist on its other intersection
    pick = np.arange(frames)
    assert forearm_turn_out(states[pick, swung, 0] - known["shoulder_r"],
                            states[pick, swung, 1] - states[pick, swung, 0], -left).min() > 0.75
    cost = _group_unary("arm_r", states, known, left, up)
    assert not cost[pick, truth].any()
    assert cost[pick, swung].min() > 30.0 * (0.75 - FOREARM_TURN)


def test_a_planted_foot_keeps_its_depth():
    """An ankle whose image stands still for 20 frames, 4 m away, while the hip comes 3 cm a
    frame towards the camera; two smooth candidates on the ankle's ray: one at a constant 4 m
    (planted), one travelling with the hip (the mirror image of a leg carried along). Relative
    to the hip the travelling one stands still, so without the step cost the Viterbi prefers it;
    with it the planted one wins (the travelling one costs (0.03 / 0.01)^2 = 9 a frame)."""
    frames = 20
    ray = np.tile(_unit([0.1, 0.3, 1.0]), (frames, 1))
    travelling = ray * (4.0 - 0.03 * np.arange(frames))[:, None]
    hip = travelling + np.array([0.0, -0.8, 0.0])
    points = np.stack([travelling, ray * 4.0], axis=1)  # (F, S=2, 3)
    positions = points[:, :, None, :]
    unary = np.zeros((frames, 2))
    step = depth_choice.planted_step_cost(points, ray, hip, still_m=0.02, sigma_m=0.01)
    assert step.shape == (frames, 2, 2)
    assert step[0].max() == 0.0
    assert step[5, 0, 0] == pytest.approx(9.0)
    assert step[5, 1, 1] == pytest.approx(0.0)
    carried, _cost = depth_choice.viterbi_second_order(positions, unary, accel_sigma_m=0.03,
                                                       origin=hip)
    assert set(carried) == {0}
    planted, _cost = depth_choice.viterbi_second_order(positions, unary, accel_sigma_m=0.03,
                                                       origin=hip, step_cost=step)
    assert set(planted[1:]) == {1}  # on frame 0 the two candidates are the same point
    # an image moving 3 cm a frame across the view (above still_m): no step cost at all
    moving = ray + np.arange(frames)[:, None] * np.array([0.03 / 4.0, 0.0, 0.0])
    assert depth_choice.planted_step_cost(points, moving, hip, still_m=0.02,
                                          sigma_m=0.01).max() == 0.0


@pytest.mark.parametrize("fps", [30.0, 60.0])
def test_planted_foot_cost_is_the_same_at_any_frame_rate(fps):
    """The same motion sampled at 30 and 60 fps: an ankle 3 m away whose image drifts 0.3 m/s
    across the view, one candidate whose distance from the camera changes 0.15 m/s. The gate
    (0.6 m/s) and the depth scale (0.3 m/s) are speeds, so each frame costs the same: weight
    1 - 0.3 / 0.6 = 0.5 times (0.15 / 0.3)^2 = 0.25, so 0.125."""
    frames = 12
    t = np.arange(frames) / fps
    across = np.stack([0.3 * t, np.zeros(frames), np.full(frames, 3.0)], axis=1)
    ray = across / np.linalg.norm(across, axis=1, keepdims=True)
    hip = across.copy()  # the joint whose distance scales the ray's turn to metres
    points = np.stack([ray * 3.0, ray * (3.0 + 0.15 * t)[:, None]], axis=1)  # (F, S=2, 3)
    states = np.stack([points, points], axis=2)  # (F, S, K=2 joints: knee, ankle), ankle used
    weight = np.ones(frames)
    step = group_step_cost("leg_l", states, {"ankle_l": ray}, {"hip_l": hip}, weight, fps=fps)
    assert step[1:, 1, 1] == pytest.approx(0.125, rel=0.02)  # staying on the moving one
    assert step[1:, 0, 0] == pytest.approx(0.0, abs=1e-9)


def test_ray_sphere_never_takes_a_point_at_the_camera():
    """On the optical axis: a sphere of 0.25 m about a point 0.3 m away meets the ray at 0.05
    and 0.55 m; 0.05 m is nearer than MIN_RANGE_M, so both choices are the far point (a cmu-walk
    track whose body came out at half its depth put an ankle 0.1 m from the camera and failed
    the solve). A sphere of 0.05 m about a point 0.1 m away: its far point, 0.15 m, for both. A
    sphere far off: near and far as they are."""
    ray = np.array([[0.0, 0.0, 1.0]])
    assert depth_choice.MIN_RANGE_M == pytest.approx(0.2)
    near_far = depth_choice.ray_sphere(ray, np.array([[0.0, 0.0, 0.3]]), 0.25)
    np.testing.assert_allclose(near_far[0, :, 2], [0.55, 0.55], atol=1e-12)
    inside = depth_choice.ray_sphere(ray, np.array([[0.0, 0.0, 0.1]]), 0.05)
    np.testing.assert_allclose(inside[0, :, 2], [0.15, 0.15], atol=1e-12)
    usual = depth_choice.ray_sphere(ray, np.array([[0.0, 0.0, 3.0]]), 0.4)
    np.testing.assert_allclose(usual[0, :, 2], [2.6, 3.4], atol=1e-12)


def test_robust_motion_cost_lets_strong_evidence_switch_states():
    """Two states held 2 m apart: the evidence favours state 0 for 10 frames, then state 1 for
    20 (5 per frame). Switching costs two steps of 2 m of second difference: at a 0.2 m scale
    that is 100 + 100 quadratically (dearer than the 50 of evidence lost by staying in state 1
    throughout) and 9 log(1 + 100 / 9) = 22.4 each through the Cauchy loss at 3 scales."""
    frames = 30
    positions = np.zeros((frames, 2, 1, 3))
    positions[:, 0, 0, 0], positions[:, 1, 0, 0] = 1.0, -1.0
    unary = np.zeros((frames, 2))
    unary[:10, 1] = 5.0
    unary[10:, 0] = 5.0
    plain, _ = depth_choice.viterbi_second_order(positions, unary, accel_sigma_m=0.2)
    robust, cost = depth_choice.viterbi_second_order(positions, unary, accel_sigma_m=0.2,
                                                     robust=3.0)
    assert plain.tolist() == [1] * frames
    assert robust.tolist() == [0] * 10 + [1] * 20
    # the cost is the two switching steps' Cauchy costs
    assert cost == pytest.approx(2 * 9.0 * np.log1p(100.0 / 9.0), rel=1e-9)


def _spinning_readings(frames, gap_rad):
    """A key triangle turning right round about the vertical at 1 turn a second, 4 m from the
    camera, read as the geometry reads it: two readings per frame turned by +-a from facing the
    camera (a the true turn folded into [0, pi]), never closer than ``gap_rad`` to facing it or
    facing away, as a triangle a few per cent off its proportions is. Returns (true keys (F, 3, 3),
    readings (F, 2, 3, 3)) camera space m, rows shoulder_l, shoulder_r, chest."""
    body = np.array([[0.18, 0.0, 0.0], [-0.18, 0.0, 0.0], [0.0, 0.0, -0.15]])

    def turned(angle):
        # the body frame (x left, y back, z up) turned by ``angle`` about z, in camera space
        # (x right, y down, z forward): facing the camera at angle 0
        c, s = np.cos(angle), np.sin(angle)
        turn = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        to_camera = np.array([[-1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
        return body @ turn.T @ to_camera.T + np.array([0.0, 0.0, 4.0])

    angles = 2.0 * np.pi * np.arange(frames) / 30.0 + 0.3
    folded = np.clip(np.abs(np.angle(np.exp(1j * angles))), gap_rad, np.pi - gap_rad)
    truth = np.stack([turned(a) for a in angles])
    readings = np.stack([[turned(a), turned(-a)] for a in folded])
    return truth, readings


def test_a_spin_is_followed_through_the_readings_gap(monkeypatch):
    """A body spinning through the point where the key triangle's two readings should meet but,
    with its proportions off, stay 60 degrees apart: the model's torso cue (the true shoulder
    line's and facing's relative depths, 0.15 of noise) tells the readings apart on the frames
    between. With a quadratic turn continuity, crossing the gap costs more than reading the spin
    as a turn back and forth; with the Cauchy loss the cue decides."""
    from core.skeleton import key_triangle, model_depth
    frames = 90
    truth, readings = _spinning_readings(frames, np.radians(30.0))
    ray = truth[:, 2] / np.linalg.norm(truth[:, 2], axis=1, keepdims=True)
    true_torso = np.einsum("fdi,fi->fd", model_depth.torso_directions(
        truth[:, 0], truth[:, 1], truth[:, 2] + np.array([0.0, 0.3, 0.0])), ray)
    noisy = true_torso + np.random.default_rng(5).normal(0.0, 0.15, true_torso.shape)
    cue = model_depth.ModelCue(depth=np.full((frames, 16), np.nan), torso=noisy,
                               weight=np.ones(frames))
    # no limb evidence: every confidence 0
    xy, confidence = np.zeros((frames, 16, 2)), np.zeros((frames, 16))

    def right_share():
        path = key_triangle.choose_body_turn(readings, np.zeros((frames, 2)), xy, confidence,
                                             fps=30.0, cue=cue)
        chosen = readings[np.arange(frames), path]
        line = chosen[:, 0] - chosen[:, 1]
        true_line = truth[:, 0] - truth[:, 1]
        clear = np.abs((true_line * ray).sum(axis=1)) > 0.3 * 0.36
        return np.mean(np.sign((line * ray).sum(axis=1)[clear])
                       == np.sign((true_line * ray).sum(axis=1)[clear]))

    assert key_triangle.TURN_ROBUST == 3.0
    # measured 1.00 and 0.50
    assert right_share() > 0.95
    monkeypatch.setattr(key_triangle, "TURN_ROBUST", None)
    assert right_share() < 0.8
