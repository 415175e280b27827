"""Retarget a VidMocap armature's motion onto any armature in the scene, baked into one Action.

The source is read as world joint positions (heads and tails of its 15 bones, frame by frame),
so whatever drives it (its keys, an NLA mix, hand edits) is what gets transferred. The maths is in
core.retarget.maths (rotations relative to each bone's rest, height scaling, root motion) and
core.retarget.foot_contact (planted feet on the target's own legs).

The target gets one Action, ``<source>_on_<target>``: its mapped bones are switched to quaternion
rotation and keyed on every frame (rotation; location on the bone that carries the root motion).
Running again empties and refills that same Action, so nothing stacks; if the Action has been
pushed down into an NLA strip, the strip keeps it and it is refilled there.

Two ways to find each bone's pose basis from its wanted world rotation:
- plain rigs (no constraints on the mapped bones' parents): in numpy from the rest matrices;
- rigs with constraints (a generated Rigify rig, whose FK controls hang from constrained MCH bones):
  by setting ``PoseBone.matrix`` level by level in body order (pelvis; spine and hips; ...),
  letting Blender evaluate the parents in between (~15 s for 120 frames of a Rigify rig).
"""

import bpy
import numpy as np

from . import anim_compat, pose_math
from .core_access import core_module, skeleton_model, vidmocap_error


def action_name(source_obj, target_obj):
    return f"{source_obj.name}_on_{target_obj.name}"


def _parents_first(bones):
    order, seen = [], set()

    def visit(bone):
        if bone.name in seen:
            return
        if bone.parent is not None:
            visit(bone.parent)
        seen.add(bone.name)
        order.append(bone)
    for bone in bones:
        visit(bone)
    return order


def rig_from_object(obj):
    """The core.retarget.maths.Rig of an armature object (rest matrices, parents, lengths, world)."""
    rt = core_module("retarget.maths")
    bones = _parents_first(obj.data.bones)
    names = tuple(b.name for b in bones)
    parents = np.array([-1 if b.parent is None else names.index(b.parent.name) for b in bones])
    rest = np.array([np.array(b.matrix_local) for b in bones], dtype=np.float64)
    lengths = np.array([b.length for b in bones], dtype=np.float64)
    return rt.Rig(names=names, parents=parents, rest=rest, lengths=lengths,
                  world=np.array(obj.matrix_world, dtype=np.float64))


def _check_source(obj):
    sk = skeleton_model()
    if obj is None or obj.type != 'ARMATURE':
        raise vidmocap_error()("retarget: the source must be a VidMocap armature")
    missing = [name for name, _h, _t in sk.BONES if name not in obj.data.bones]
    if missing:
        raise vidmocap_error()(f"retarget: source {obj.name!r} has no bone {missing[0]!r} "
                               f"(not a VidMocap armature)")


def source_rest_joints(obj):
    """(16, 3) world joints of the source armature's rest pose, metres."""
    sk = skeleton_model()
    world = np.array(obj.matrix_world, dtype=np.float64)
    out = np.zeros((len(sk.JOINTS), 3))
    for name, head, tail in sk.BONES:
        bone = obj.data.bones[name]
        for joint, point in ((head, bone.head_local), (tail, bone.tail_local)):
            out[sk.JOINT_INDEX[joint]] = world[:3, :3] @ np.array(point) + world[:3, 3]
    return out


def source_frames(scene, obj):
    """The frames to bake: the source Action's key range, else the scene's range."""
    anim = obj.animation_data
    if anim is not None and anim.action is not None:
        first, last = anim.action.frame_range
        return np.arange(int(round(first)), int(round(last)) + 1)
    return np.arange(scene.frame_start, scene.frame_end + 1)


def source_joints(scene, obj, frames):
    """(F, 16, 3) world joints of the evaluated source armature on ``frames``, metres."""
    sk = skeleton_model()
    out = np.zeros((len(frames), len(sk.JOINTS), 3))
    current = scene.frame_current
    try:
        for i, frame in enumerate(frames):
            scene.frame_set(int(frame))
            world = np.array(obj.matrix_world, dtype=np.float64)
            for name, head, tail in sk.BONES:
                pose_bone = obj.pose.bones[name]
                for joint, point in ((head, pose_bone.head), (tail, pose_bone.tail)):
                    out[i, sk.JOINT_INDEX[joint]] = world[:3, :3] @ np.array(point) + world[:3, 3]
    finally:
        scene.frame_set(current)
    return out


def _reset_pose(obj):
    """Every pose bone back to its rest (basis = identity)."""
    for pose_bone in obj.pose.bones:
        pose_bone.location = (0.0, 0.0, 0.0)
        pose_bone.rotation_quaternion = (1.0, 0.0, 0.0, 0.0)
        pose_bone.rotation_euler = (0.0, 0.0, 0.0)
        pose_bone.rotation_axis_angle = (0.0, 0.0, 1.0, 0.0)
        pose_bone.scale = (1.0, 1.0, 1.0)


def _constrained_upstream(obj, bone_names):
    """True if a mapped bone or any of its parents has an enabled constraint."""
    for name in bone_names:
        bone = obj.data.bones[name]
        while bone is not None:
            if any(not c.mute for c in obj.pose.bones[bone.name].constraints):
                return True
            bone = bone.parent
    return False


def _rigify_switch_to_fk(obj):
    """Generated Rigify rigs: put the limbs in FK, so their FK controls move them."""
    bm = core_module("retarget.bone_mapping")
    for bone, prop in bm.RIGIFY_FK_SWITCHES.items():
        pose_bone = obj.pose.bones.get(bone)
        if pose_bone is not None and prop in pose_bone.keys():
            pose_bone[prop] = 1.0


def _evaluated_bases(view_layer, obj, rig, world_rotations, root, root_head, levels, *,
                     fixed=None):
    """Pose bases {bone index: (F, 4, 4)} found by setting ``PoseBone.matrix`` and evaluating.

    ``levels``: lists of bone indices, in body order (pelvis, then spine and hips, ...); on every
    frame each level is set after a depsgraph update, so that the parents of its bones
    (constraints included) are where they will be. ``fixed``: {bone index: (F, 4, 4)} bases
    put back on every frame first (bones solved before). Also returns the posed armature-space
    matrices {bone index: (F, 4, 4)} of the solved bones.
    """
    from mathutils import Matrix
    n_frames = root_head.shape[0]
    world = np.asarray(rig.world, dtype=np.float64)
    obj_rot = world[:3, :3] / np.cbrt(abs(np.linalg.det(world[:3, :3])))
    inv_world = np.linalg.inv(world)
    bones = [b for level in levels for b in level]
    basis = {b: np.zeros((n_frames, 4, 4)) for b in bones}
    posed = {b: np.zeros((n_frames, 4, 4)) for b in bones}
    pose_bones = {b: obj.pose.bones[rig.names[b]] for b in bones}
    fixed_bones = {b: obj.pose.bones[rig.names[b]] for b in (fixed or {})}
    for f in range(n_frames):
        for b, pose_bone in fixed_bones.items():
            pose_bone.matrix_basis = Matrix(fixed[b][f].tolist())
        for level in levels:
            view_layer.update()
            for b in level:
                pose_bone = pose_bones[b]
                wanted = np.eye(4)
                # armature-space rotation W_rot^T R_world; the head stays where the parents put it
                wanted[:3, :3] = obj_rot.T @ world_rotations[b][f]
                if b == root:
                    wanted[:3, 3] = inv_world[:3, :3] @ root_head[f] + inv_world[:3, 3]
                else:
                    wanted[:3, 3] = np.array(pose_bone.matrix)[:3, 3]
                pose_bone.matrix = Matrix(wanted.tolist())
                if b != root:
                    pose_bone.location = (0.0, 0.0, 0.0)
        view_layer.update()
        for b in bones:
            basis[b][f] = np.array(pose_bones[b].matrix_basis)
            posed[b][f] = np.array(pose_bones[b].matrix)
    return basis, posed


def _legs_from_posed(rig, mapping, posed):
    """Hips, knees, ankles (F, 2, 3) world, from posed matrices {bone: (F, 4, 4)} of the legs."""
    world = np.asarray(rig.world, dtype=np.float64)

    def head_tail(b):
        head = posed[b][:, :3, 3]
        tail = head + posed[b][:, :3, 1] * rig.lengths[b]
        return head @ world[:3, :3].T + world[:3, 3], tail @ world[:3, :3].T + world[:3, 3]
    thighs = [head_tail(rig.index(mapping[f"thigh_{s}"])) for s in "lr"]
    shins = [head_tail(rig.index(mapping[f"shin_{s}"])) for s in "lr"]
    hips = np.stack([t[0] for t in thighs], axis=1)
    knees = np.stack([s[0] for s in shins], axis=1)
    ankles = np.stack([s[1] for s in shins], axis=1)
    return hips, knees, ankles


def _retarget_evaluated(view_layer, obj, rig, mapping, joints, rest, *, in_place, cleaner):
    """core.retarget.maths.retarget for a constrained rig: (bases {bone index: (F, 4, 4)}, root)."""
    rt = core_module("retarget.maths")
    plain = rt.retarget(joints, rest, rig, mapping, in_place=in_place)
    # body order, level by level: a Rigify control's parents follow the controls above it
    # through constraints, not through its bone parents
    depth = {}
    for slot, bone in mapping.items():
        if bone:
            depth.setdefault(rt.slot_depth(slot), []).append(rig.index(bone))
    levels = [depth[d] for d in sorted(depth)]
    _reset_pose(obj)
    basis, posed = _evaluated_bases(view_layer, obj, rig, plain.world_rotations, plain.root,
                                    plain.root_head, levels)
    if cleaner is None:
        return basis, plain.root
    hips, knees, ankles = _legs_from_posed(rig, mapping, posed)
    new_knees, new_ankles = cleaner(hips, knees, ankles)
    rotations = dict(plain.world_rotations)
    legs = []
    for side, s in enumerate("lr"):
        thigh, shin = rig.index(mapping[f"thigh_{s}"]), rig.index(mapping[f"shin_{s}"])
        # swing each leg bone from its old direction onto the cleaned one (roll untouched)
        rotations[thigh] = rt.swing_rotation(knees[:, side] - hips[:, side],
                                             new_knees[:, side] - hips[:, side]) @ rotations[thigh]
        rotations[shin] = rt.swing_rotation(ankles[:, side] - knees[:, side],
                                            new_ankles[:, side] - new_knees[:, side]) \
            @ rotations[shin]
        legs += [thigh, shin]
    fixed = {b: m for b, m in basis.items() if b not in legs}
    leg_basis, _posed = _evaluated_bases(view_layer, obj, rig, rotations, plain.root,
                                         plain.root_head, [legs[0::2], legs[1::2]], fixed=fixed)
    basis.update(leg_basis)
    return basis, plain.root


def resolve_mapping(target_obj, mapping=None):
    """The mapping to use: ``mapping`` checked against the target, else the automatic one."""
    bm = core_module("retarget.bone_mapping")
    names = [b.name for b in target_obj.data.bones]
    mapping = bm.auto_map(names) if mapping is None else dict(mapping)
    full = {slot: mapping.get(slot, "") for slot in bm.SLOTS}
    bm.check_mapping(full, names, where=f"bone mapping for {target_obj.name!r}")
    return full


def retarget_scene(scene, source_obj, target_obj, *, mapping=None, in_place=False,
                   foot_contact=True, view_layer=None):
    """Bake the source armature's motion onto ``target_obj``; returns the Action.

    mapping: {slot: target bone} (core.retarget.bone_mapping.SLOTS), None for the automatic one;
    in_place: drop the horizontal root travel; foot_contact: pin the target's planted feet.
    Raises VidmocapError (one line) for a bad source, target or mapping.
    """
    rt = core_module("retarget.maths")
    fc = core_module("retarget.foot_contact")
    bm = core_module("retarget.bone_mapping")
    _check_source(source_obj)
    if target_obj is None or target_obj.type != 'ARMATURE':
        raise vidmocap_error()("retarget: the target must be an armature")
    if target_obj == source_obj:
        raise vidmocap_error()("retarget: the target must be another armature than the source")
    view_layer = view_layer or bpy.context.view_layer
    mapping = resolve_mapping(target_obj, mapping)
    frames = source_frames(scene, source_obj)
    joints = source_joints(scene, source_obj, frames)
    if not np.all(np.isfinite(joints)):
        raise vidmocap_error()(f"retarget: source {source_obj.name!r} has non-finite joints")
    rest = source_rest_joints(source_obj)
    fps = scene.render.fps / scene.render.fps_base
    rig = rig_from_object(target_obj)
    cleaner = None
    if foot_contact:
        _heads, tails, _rot = rt.rest_world(rig)
        # the planted ankle height: the target's rest ankles (its feet stand on its floor)
        floor = float(np.mean([tails[rig.index(mapping[f"shin_{s}"])][2] for s in "lr"]))
        cleaner = fc.leg_cleaner(fps, floor_z=floor)
    keyed_names = [bone for bone in mapping.values() if bone]
    if bm.detect_scheme(rig.names) == "rigify":
        _rigify_switch_to_fk(target_obj)
    if _constrained_upstream(target_obj, keyed_names):
        bases, root = _retarget_evaluated(view_layer, target_obj, rig, mapping, joints, rest,
                                          in_place=in_place, cleaner=cleaner)
    else:
        result = rt.retarget(joints, rest, rig, mapping, in_place=in_place, legs_cleaner=cleaner)
        bases = {b: result.basis[:, b] for b in result.keyed}
        root = result.root
    return _bake(target_obj, action_name(source_obj, target_obj), rig, frames, bases, root)


def _used_by_strips(obj, action):
    anim = obj.animation_data
    if anim is None:
        return False
    return any(strip.action == action for track in anim.nla_tracks for strip in track.strips)


def _bake(obj, name, rig, frames, bases, root):
    """Key ``bases`` {bone index: (F, 4, 4)} on ``frames`` into the Action ``name`` of ``obj``."""
    existing = bpy.data.actions.get(name)
    in_strips = existing is not None and _used_by_strips(obj, existing)
    previous = obj.animation_data.action if obj.animation_data else None
    action = anim_compat.assign_action(obj, name)
    _reset_pose(obj)
    for b, basis in bases.items():
        bone = rig.names[b]
        obj.pose.bones[bone].rotation_mode = 'QUATERNION'
        quats = pose_math.continuous(pose_math.quaternions_from_matrices(basis[:, :3, :3]))
        anim_compat.key_array(obj, action, f'pose.bones["{bone}"].rotation_quaternion', frames,
                              quats, bone)
        if b == root:
            anim_compat.key_array(obj, action, f'pose.bones["{bone}"].location', frames,
                                  basis[:, :3, 3], bone)
    if in_strips:
        # the Action already plays from an NLA strip: refilled there, not played twice
        obj.animation_data.action = previous if previous is not action else None
    return action
