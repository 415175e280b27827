"""Known answers for core.retarget.maths: rotations relative to rest poses, scaling, root motion."""

import math

import numpy as np
import pytest

from core.retarget import maths as rt
from core.errors import VidmocapError
from core.body import JOINT_INDEX as J
from core.sample import walk_motion, wave_motion

HEIGHT = 1.75


def _rot_z(angle):
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def mixamo_like_rig(rng, *, scale=1.2, arm_drop_deg=0.0, random_rolls=True, world=None):
    """A Mixamo-named rig with the VidMocap proportions times ``scale``, arms held out sideways
    and dropped ``arm_drop_deg`` below horizontal (0: T-pose, 45: A-pose), random bone rolls, a
    two-bone spine, hands and feet. Heads and tails in armature space (= world when world=None).
    """
    rest = rt.rest_joints(HEIGHT * scale)
    p = {name: rest[i] for name, i in J.items()}
    roll = (lambda: rng.uniform(-math.pi, math.pi)) if random_rolls else (lambda: 0.0)
    drop = math.radians(arm_drop_deg)
    bones = []
    mid_spine = 0.5 * (p["pelvis"] + p["chest"])
    bones.append(("Hips", None, p["pelvis"], p["pelvis"] + [0, 0, 0.1], roll()))
    bones.append(("Spine", "Hips", p["pelvis"], mid_spine, roll()))
    bones.append(("Spine1", "Spine", mid_spine, p["chest"], roll()))
    bones.append(("Neck", "Spine1", p["chest"], p["neck"], roll()))
    bones.append(("Head", "Neck", p["neck"], p["head_top"], roll()))
    for side, sign, name in (("l", 1.0, "Left"), ("r", -1.0, "Right")):
        shoulder = p[f"shoulder_{side}"]
        upper = np.linalg.norm(p[f"elbow_{side}"] - shoulder)
        lower = np.linalg.norm(p[f"wrist_{side}"] - p[f"elbow_{side}"])
        out = np.array([sign * math.cos(drop), 0.0, -math.sin(drop)])
        elbow = shoulder + upper * out
        wrist = elbow + lower * out
        bones.append((f"{name}Shoulder", "Spine1", p["chest"], shoulder, roll()))
        bones.append((f"{name}Arm", f"{name}Shoulder", shoulder, elbow, roll()))
        bones.append((f"{name}ForeArm", f"{name}Arm", elbow, wrist, roll()))
        bones.append((f"{name}Hand", f"{name}ForeArm", wrist, wrist + 0.08 * out, roll()))
        bones.append((f"{name}UpLeg", "Hips", p[f"hip_{side}"], p[f"knee_{side}"], roll()))
        bones.append((f"{name}Leg", f"{name}UpLeg", p[f"knee_{side}"], p[f"ankle_{side}"], roll()))
        bones.append((f"{name}Foot", f"{name}Leg", p[f"ankle_{side}"],
                      p[f"ankle_{side}"] + [0, -0.15, -0.05], roll()))
    bones = [(f"mixamorig:{n}", None if q is None else f"mixamorig:{q}", h, t, r)
             for n, q, h, t, r in bones]
    return rt.rig_from_bones(bones, world=world)


def test_swing_rotation_known_answers():
    r = rt.swing_rotation([1.0, 0.0, 0.0], [0.0, 2.0, 0.0])
    assert np.allclose(r, _rot_z(math.pi / 2), atol=1e-12)
    half = rt.swing_rotation([0.0, 0.0, 1.0], [0.0, 0.0, -3.0])
    assert np.allclose(half @ [0, 0, 1], [0, 0, -1], atol=1e-12)
    assert np.isclose(np.linalg.det(half), 1.0)


def test_swing_rotation_random(rng):
    a, b = rng.normal(size=(50, 3)), rng.normal(size=(50, 3))
    r = rt.swing_rotation(a, b)
    assert np.allclose(r @ np.swapaxes(r, 1, 2), np.eye(3), atol=1e-12)
    assert np.allclose(np.linalg.det(r), 1.0)
    turned = np.einsum("nij,nj->ni", r, a)
    assert np.allclose(rt.normalize(turned), rt.normalize(b), atol=1e-12)
    # shortest: the axis is perpendicular to both directions
    assert np.allclose(np.einsum("nij,nj->ni", r, np.cross(a, b)), np.cross(a, b), atol=1e-9)


def test_joint_deltas_identity_at_rest_and_follow_bones():
    rest = rt.rest_joints(HEIGHT)
    deltas = rt.joint_deltas(np.repeat(rest[None], 3, axis=0), rest)
    for slot, d in deltas.items():
        assert np.allclose(d, np.eye(3), atol=1e-12), slot
    joints = walk_motion(40, fps=30.0, height_m=HEIGHT)
    deltas = rt.joint_deltas(joints, rest)
    from core.body import BONES
    for name, head, tail in BONES:
        want = rt.normalize(joints[:, J[tail]] - joints[:, J[head]])
        got = rt.normalize(deltas[name] @ (rest[J[tail]] - rest[J[head]]))
        assert np.allclose(got, want, atol=1e-9), name


def _auto(rig):
    from core.retarget.bone_mapping import auto_map
    return auto_map(rig.names)


def _effector_error(joints, rest, rig, mapping, **kw):
    result = rt.retarget(joints, rest, rig, mapping, **kw)
    want = rt.scaled_source(joints, rest, rig, mapping, in_place=kw.get("in_place", False))
    got = rt.effector_positions(rig, mapping, result.pose)
    idx = [J[n] for n in rt.EFFECTOR_JOINTS]
    return result, np.linalg.norm(got - want[:, idx], axis=-1)


@pytest.mark.parametrize("arm_drop_deg", [0.0, 45.0])
def test_same_proportions_follow_the_source(rng, arm_drop_deg):
    """T-pose and A-pose rests, random rolls, a turned and scaled object: hands and feet land on
    the scaled source's within 1 cm for a 2.1 m target (the pelvis frame takes its pitch from
    the spine, which moves the hip joints by a few millimetres)."""
    world = np.eye(4)
    world[:3, :3] = 0.01 * _rot_z(0.7)           # a centimetre rig turned about Z, as FBX imports
    world[:3, 3] = [2.0, -1.0, 0.0]
    rig = mixamo_like_rig(rng, scale=1.2, arm_drop_deg=arm_drop_deg)
    joints = walk_motion(60, fps=30.0, height_m=HEIGHT)
    rest = rt.rest_joints(HEIGHT)
    mapping = _auto(rig)
    result, err = _effector_error(joints, rest, rig, mapping)
    assert math.isclose(result.scale, 1.2, rel_tol=1e-9)
    assert err.max() < 0.01, err.max()
    # the same through an object matrix (scaled, turned, moved): rest and pose transform with it
    cm_rig = rt.Rig(rig.names, rig.parents, rig.rest.copy(), rig.lengths, world)
    cm_rig.rest[:, :3, 3] = (rig.rest[:, :3, 3] - world[:3, 3]) @ _rot_z(0.7) / 0.01
    cm_rig.rest[:, :3, :3] = _rot_z(0.7).T @ rig.rest[:, :3, :3]
    cm_rig = rt.Rig(cm_rig.names, cm_rig.parents, cm_rig.rest, rig.lengths / 0.01, world)
    _result, err_cm = _effector_error(joints, rest, cm_rig, mapping)
    assert np.allclose(err_cm, err, atol=1e-9)


def test_rig_facing_the_other_way_turns_round(rng):
    """A rig standing facing +Y (its left on -X) walks facing -Y like the source: same hands
    and feet as the same rig facing -Y."""
    rig = mixamo_like_rig(rng, scale=1.2, arm_drop_deg=20.0)
    turned = rt.Rig(rig.names, rig.parents, rig.rest.copy(), rig.lengths, rig.world)
    half_turn = _rot_z(math.pi)
    turned.rest[:, :3, :3] = half_turn @ rig.rest[:, :3, :3]
    turned.rest[:, :3, 3] = rig.rest[:, :3, 3] @ half_turn.T
    joints = walk_motion(30, fps=30.0, height_m=HEIGHT)
    rest = rt.rest_joints(HEIGHT)
    mapping = _auto(rig)
    facing = rt.effector_positions(rig, mapping, rt.retarget(joints, rest, rig, mapping).pose)
    back = rt.effector_positions(turned, mapping, rt.retarget(joints, rest, turned, mapping).pose)
    assert np.allclose(back, facing, atol=1e-9)


def test_rolls_do_not_twist_limbs(rng):
    """Two rigs that differ only in their bones' rolls: every posed bone points the same way and
    differs from the other rig's by the same turn about its own axis as at rest."""
    rolled = mixamo_like_rig(np.random.default_rng(1), arm_drop_deg=30.0, random_rolls=True)
    plain = mixamo_like_rig(np.random.default_rng(1), arm_drop_deg=30.0, random_rolls=False)
    joints = wave_motion(40, fps=30.0, height_m=HEIGHT)
    rest = rt.rest_joints(HEIGHT)
    mapping = _auto(plain)
    a = rt.retarget(joints, rest, rolled, mapping)
    b = rt.retarget(joints, rest, plain, mapping)
    rest_relation = np.swapaxes(plain.rest[:, :3, :3], -1, -2) @ rolled.rest[:, :3, :3]
    pose_relation = np.swapaxes(b.pose[..., :3, :3], -1, -2) @ a.pose[..., :3, :3]
    assert np.allclose(pose_relation, rest_relation[None], atol=1e-9)


def test_in_place_and_scale(rng):
    rig = mixamo_like_rig(rng, scale=0.5)
    joints = walk_motion(50, fps=30.0, height_m=HEIGHT, speed_mps=1.4)
    rest = rt.rest_joints(HEIGHT)
    mapping = _auto(rig)
    moving = rt.retarget(joints, rest, rig, mapping)
    still = rt.retarget(joints, rest, rig, mapping, in_place=True)
    heads, _ = rt.heads_tails_world(rig, still.pose)
    root_path = heads[:, still.root]
    assert np.ptp(root_path[:, :2], axis=0).max() < 1e-12
    moving_heads, _ = rt.heads_tails_world(rig, moving.pose)
    travel = moving_heads[-1, moving.root] - moving_heads[0, moving.root]
    source_travel = joints[-1, J["pelvis"]] - joints[0, J["pelvis"]]
    assert np.allclose(travel, 0.5 * source_travel, atol=1e-9)
    assert np.allclose(moving_heads[:, moving.root, 2], root_path[:, 2], atol=1e-12)


def test_missing_bones_are_one_line_errors(rng):
    rig = mixamo_like_rig(rng)
    rest = rt.rest_joints(HEIGHT)
    joints = np.repeat(rest[None], 2, axis=0)
    mapping = dict(_auto(rig), head="mixamorig:Nope")
    with pytest.raises(VidmocapError, match="Nope"):
        rt.retarget(joints, rest, rig, mapping)
    with pytest.raises(VidmocapError, match="frames, 16, 3"):
        rt.retarget(joints[:, :5], rest, rig, _auto(rig))


def test_slot_depth_follows_the_body():
    assert rt.slot_depth("pelvis") == 0
    assert rt.slot_depth("spine") == 1 and rt.slot_depth("hip_l") == 1
    assert rt.slot_depth("clavicle_r") == 2 and rt.slot_depth("thigh_r") == 2
    assert rt.slot_depth("forearm_l") == 4 and rt.slot_depth("shin_l") == 3


def test_benchmark_walk_clip(repo_root, tmp_path):
    """benchmarks/retarget.py on the walk clip (skipped without ../shared/bench): the clip's own
    character gets feet within 1 cm and hands within 3 cm of gt, and the clean-up stops the
    planted feet sliding."""
    bench = repo_root.parent / "shared" / "bench"
    if not (bench / "clips" / "walk" / "gt.json").exists():
        pytest.skip("no ../shared/bench")
    from benchmarks.retarget import run_retarget
    rows = run_retarget(str(bench / "clips" / "walk"), str(bench / "bvh"), str(tmp_path))
    assert [row["target"] for row in rows] == ["same character", "legs +10%"]
    same = rows[0]
    assert same["foot_err_mm"] < 10 and same["hand_err_mm"] < 30
    for row in rows:
        assert row["slide_after_mm_s"] < 0.2 * row["slide_before_mm_s"]
        assert row["penetration_after_mm"] == 0.0
    assert (tmp_path / "walk.retarget.json").exists()
