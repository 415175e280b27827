"""Retargeting, foot contact and export inside Blender (the bpy module, 5.0.1).

The source is a VidMocap-named armature built here and keyed with the procedural walk through
the add-on's own pose maths; targets are Blender's human metarig (Rigify) and a Mixamo-named rig
in an A-pose with random rolls, in centimetres under an object turned 90 degrees about X (as a
Mixamo FBX imports).
"""

import math

import numpy as np
import pytest

import bpy

from core.retarget import maths as rt  # noqa: E402
from core.body import BONES, JOINT_INDEX as J  # noqa: E402
from core.sample import walk_motion  # noqa: E402

HEIGHT = 1.75
FPS = 30
N_FRAMES = 48


@pytest.fixture
def scene():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps = FPS
    scene.frame_start, scene.frame_end = 1, N_FRAMES
    return scene


def _armature(scene, name, bones, matrix_world=None):
    """An armature object from [(name, parent, head, tail, roll)] in armature space."""
    from mathutils import Matrix
    data = bpy.data.armatures.new(name)
    obj = bpy.data.objects.new(name, data)
    scene.collection.objects.link(obj)
    if matrix_world is not None:
        obj.matrix_world = Matrix(np.asarray(matrix_world).tolist())
    bpy.context.view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode='EDIT')
    edit = {}
    for bone_name, parent, head, tail, roll in bones:
        eb = data.edit_bones.new(bone_name)
        eb.head, eb.tail, eb.roll = tuple(head), tuple(tail), roll
        if parent is not None:
            eb.parent = edit[parent]
        edit[bone_name] = eb
    bpy.ops.object.mode_set(mode='OBJECT')
    return obj


def _vidmocap_source(scene, joints):
    """A VidMocap armature (spine root, hips hang from it) keyed with ``joints`` (F, 16, 3)."""
    from vidmocap_addon import anim_compat, pose_math
    rest = rt.rest_joints(HEIGHT)
    by_tail = {tail: name for name, _head, tail in BONES}
    parents = {name: (by_tail.get(head) or (None if name == "spine" else "spine"))
               for name, head, _tail in BONES}
    bones = [(name, parents[name], rest[J[head]], rest[J[tail]], 0.0) for name, head, tail in BONES]
    obj = _armature(scene, "VidMocap_walk", bones)
    rest_rot = {b.name: np.array(b.matrix_local)[:3, :3] for b in obj.data.bones}
    rotations = pose_math.pose_rotations(joints, J, BONES, parents, rest_rot)
    location = (joints[:, J["pelvis"]] - rest[J["pelvis"]]) @ rest_rot["spine"]
    frames = np.arange(1, len(joints) + 1)
    action = anim_compat.assign_action(obj, "walk")
    anim_compat.key_array(obj, action, 'pose.bones["spine"].location', frames, location, "spine")
    for pose_bone in obj.pose.bones:
        pose_bone.rotation_mode = 'QUATERNION'
        anim_compat.key_array(obj, action, f'pose.bones["{pose_bone.name}"].rotation_quaternion',
                              frames, rotations[pose_bone.name], pose_bone.name)
    return obj


def _mixamo_target(scene):
    """Mixamo names, A-pose (arms 45 degrees down), random rolls, 1.2 x the source's size, bones
    in centimetres with Y up, under an object matrix 0.01 x (90 degrees about X)."""
    from test_retarget import mixamo_like_rig
    rig = mixamo_like_rig(np.random.default_rng(11), scale=1.2, arm_drop_deg=45.0)
    x90 = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])   # armature Y up -> world Z up
    world = np.eye(4)
    world[:3, :3] = 0.01 * x90
    to_armature = x90.T / 0.01
    bones = []
    for b, name in enumerate(rig.names):
        head = rig.rest[b, :3, 3]
        tail = head + rig.rest[b, :3, 1] * rig.lengths[b]
        parent = None if rig.parents[b] < 0 else rig.names[rig.parents[b]]
        roll = float(np.random.default_rng(b).uniform(-math.pi, math.pi))
        bones.append((name, parent, to_armature @ head, to_armature @ tail, roll))
    return _armature(scene, "Mixamo", bones, world)


def _metarig(scene):
    import addon_utils
    if "rigify" not in {module.__name__ for module in addon_utils.modules()}:
        pytest.skip("this Blender build has no Rigify")
    addon_utils.enable("rigify", default_set=True)
    bpy.ops.object.armature_human_metarig_add()
    return bpy.context.view_layer.objects.active


def _world_paths(scene, obj, frames, bone_names, end="tail", *, armature_space=False):
    """(F, B, 3) bone heads or tails over frames, world (or armature) coordinates."""
    out = np.zeros((len(frames), len(bone_names), 3))
    for i, frame in enumerate(frames):
        scene.frame_set(int(frame))
        world = np.eye(4) if armature_space else np.array(obj.matrix_world)
        for k, name in enumerate(bone_names):
            point = getattr(obj.pose.bones[name], end)
            out[i, k] = world[:3, :3] @ np.array(point) + world[:3, 3]
    return out


def _effector_error(scene, source, target, mapping, joints):
    """Hands and feet of the retargeted target against the source's, (F, 4) metres each:
    absolute (source scaled by height about the hip centre) and limb-relative (each limb
    scaled to the target's length, from its shoulder or hip); order wrist_l, wrist_r, ankle_l,
    ankle_r."""
    from vidmocap_addon import retarget as addon_rt
    rig = addon_rt.rig_from_object(target)
    rest = addon_rt.source_rest_joints(source)
    frames = np.arange(1, len(joints) + 1)
    want = rt.scaled_source(joints, rest, rig, mapping)[:, [J[n] for n in rt.EFFECTOR_JOINTS]]
    limbs = (("upper_arm_l", "forearm_l"), ("upper_arm_r", "forearm_r"),
             ("thigh_l", "shin_l"), ("thigh_r", "shin_r"))
    ends = _world_paths(scene, target, frames, [mapping[lower] for _u, lower in limbs])
    roots = _world_paths(scene, target, frames, [mapping[upper] for upper, _l in limbs], "head")
    relative = np.zeros((len(frames), 4))
    for k, (upper, lower) in enumerate(limbs):
        _name, root, mid = next(bone for bone in BONES if bone[0] == upper)
        end = next(bone for bone in BONES if bone[0] == lower)[2]
        source_length = (np.linalg.norm(rest[J[mid]] - rest[J[root]])
                         + np.linalg.norm(rest[J[end]] - rest[J[mid]]))
        target_length = ((target.data.bones[mapping[upper]].length
                          + target.data.bones[mapping[lower]].length)
                         * target.matrix_world.to_scale()[0])
        source_vec = joints[:, J[end]] - joints[:, J[root]]
        relative[:, k] = np.linalg.norm(ends[:, k] - roots[:, k]
                                        - source_vec * (target_length / source_length), axis=-1)
    return np.linalg.norm(ends - want, axis=-1), relative


def _twist_deg(obj, bone_names, frames, scene):
    """Largest turn (degrees) of each bone's pose rotation about its own axis (swing-twist)."""
    worst = 0.0
    for frame in frames:
        scene.frame_set(int(frame))
        for name in bone_names:
            q = obj.pose.bones[name].rotation_quaternion
            # twist about local Y: the quaternion's (w, y) part
            worst = max(worst, math.degrees(2.0 * math.atan2(abs(q.y), abs(q.w))))
    return worst


LIMBS = ("upper_arm_l", "forearm_l", "upper_arm_r", "forearm_r", "thigh_l", "shin_l",
         "thigh_r", "shin_r")


def test_mixamo_a_pose_follows_the_source(scene):
    """Same proportions (x 1.2): hands and feet within 1 cm of the scaled source's (2.1 m tall
    target; the pelvis frame's pitch comes from the spine), limb twist under 1 degree."""
    from vidmocap_addon import retarget as addon_rt
    joints = walk_motion(N_FRAMES, fps=FPS, height_m=HEIGHT)
    source = _vidmocap_source(scene, joints)
    target = _mixamo_target(scene)
    action = addon_rt.retarget_scene(scene, source, target, foot_contact=False)
    mapping = addon_rt.resolve_mapping(target)
    assert action.name == "VidMocap_walk_on_Mixamo"
    err, relative = _effector_error(scene, source, target, mapping, joints)
    print("mixamo effector error max (m):", err.max(axis=0), relative.max(axis=0))
    assert err.max() < 0.01, err.max(axis=0)
    assert relative.max() < 1e-4
    limbs = [mapping[s] for s in LIMBS]
    assert _twist_deg(target, limbs, range(1, N_FRAMES + 1, 4), scene) < 1.0


def test_rerun_replaces_and_nla_strip_is_refilled(scene):
    from vidmocap_addon import anim_compat, retarget as addon_rt
    joints = walk_motion(N_FRAMES, fps=FPS, height_m=HEIGHT)
    source = _vidmocap_source(scene, joints)
    target = _mixamo_target(scene)
    first = addon_rt.retarget_scene(scene, source, target)
    n_curves = len(anim_compat.fcurves(first))
    n_actions = len(bpy.data.actions)
    second = addon_rt.retarget_scene(scene, source, target, in_place=True)
    assert second == first and len(bpy.data.actions) == n_actions
    assert len(anim_compat.fcurves(second)) == n_curves
    # pushed down into the NLA, then retargeted again: still one strip, nothing active on top
    track = target.animation_data.nla_tracks.new()
    track.strips.new(second.name, 1, second)
    target.animation_data.action = None
    third = addon_rt.retarget_scene(scene, source, target)
    assert third == second and target.animation_data.action is None
    assert sum(len(t.strips) for t in target.animation_data.nla_tracks) == 1
    assert len(anim_compat.fcurves(third)) == n_curves


def _direction_error_deg(scene, source, target, mapping, slots, frames):
    """Largest angle (degrees) between a mapped target bone and its source bone, over frames."""
    names_t = [mapping[s] for s in slots]
    t = _world_paths(scene, target, frames, names_t, "tail") - _world_paths(
        scene, target, frames, names_t, "head")
    s = _world_paths(scene, source, frames, list(slots), "tail") - _world_paths(
        scene, source, frames, list(slots), "head")
    cos = np.sum(rt.normalize(t) * rt.normalize(s), axis=-1)
    return float(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))).max())


def test_metarig_follows_the_source(scene):
    """Blender's human metarig: 2 m tall, arms 0.27 of its height against the source's 0.33,
    thigh longer than shin. Every limb bone points where the source's points (within 0.5 deg);
    hands and feet after scaling each limb to the metarig's own length within 2 cm and 5 cm
    (the rest is the metarig's other thigh-to-shin ratio); absolute (height-scaled about the hip
    centre) feet within 6 cm, hands within 15 cm (its shorter arms and torso); limbs untwisted;
    with foot contact on, the planted feet hold within 1 cm."""
    from vidmocap_addon import retarget as addon_rt
    from core.retarget import foot_contact as fc
    joints = walk_motion(N_FRAMES, fps=FPS, height_m=HEIGHT)
    source = _vidmocap_source(scene, joints)
    target = _metarig(scene)
    mapping = addon_rt.resolve_mapping(target)
    assert mapping["pelvis"] == "spine" and mapping["upper_arm_l"] == "upper_arm.L"
    addon_rt.retarget_scene(scene, source, target, foot_contact=False)
    frames = np.arange(1, N_FRAMES + 1)
    assert _direction_error_deg(scene, source, target, mapping, LIMBS, frames) < 0.5
    err, relative = _effector_error(scene, source, target, mapping, joints)
    print("metarig effector error max (m):", err.max(axis=0), relative.max(axis=0))
    assert relative[:, :2].max() < 0.02 and relative[:, 2:].max() < 0.05
    assert err[:, :2].max() < 0.15 and err[:, 2:].max() < 0.06
    limbs = [mapping[s] for s in LIMBS]
    assert _twist_deg(target, limbs, range(1, N_FRAMES + 1, 4), scene) < 1.0
    # a walk whose planted feet slide 3 cm a step (test_foot_contact._planted_walk)
    from test_foot_contact import _planted_walk
    walk, stance = _planted_walk(slide_m=0.03)
    scene.frame_end = len(walk)
    slipping = _vidmocap_source(scene, walk)
    addon_rt.retarget_scene(scene, slipping, target, foot_contact=True)
    feet = _world_paths(scene, target, np.arange(1, len(walk) + 1),
                        [mapping["shin_l"], mapping["shin_r"]])
    drift = fc.contact_drift(feet, stance)
    print("metarig planted-foot drift (m):", drift.max())
    assert drift.max() < 0.01


def _bvh_round_trip(scene, obj, path):
    from vidmocap_addon import export
    export.export_bvh(str(path), obj, scene=scene)
    before = set(bpy.data.objects)
    # a BVH holds the armature's own space and units: read it back without an axis change
    bpy.ops.import_anim.bvh(filepath=str(path), rotate_mode='NATIVE', use_fps_scale=False,
                            update_scene_fps=False, update_scene_duration=False, global_scale=1.0,
                            axis_forward='Y', axis_up='Z')
    (imported,) = set(bpy.data.objects) - before
    return imported


def test_bvh_export_reimports_with_the_same_joint_paths(scene, tmp_path):
    joints = walk_motion(N_FRAMES, fps=FPS, height_m=HEIGHT)
    source = _vidmocap_source(scene, joints)
    imported = _bvh_round_trip(scene, source, tmp_path / "walk.bvh")
    names = [name for name, _h, _t in BONES]
    frames = np.arange(1, N_FRAMES + 1)
    # the joints: every bone's head and the end sites (tails of head, forearms, shins)
    leaves = ["head", "forearm_l", "forearm_r", "shin_l", "shin_r"]
    for bones, end in ((names, "head"), (leaves, "tail")):
        a = _world_paths(scene, source, frames, bones, end, armature_space=True)
        b = _world_paths(scene, imported, frames, bones, end, armature_space=True)
        assert np.abs(a - b).max() < 1e-4, end


def test_retargeted_rig_exports_bvh_and_fbx(scene, tmp_path):
    """BVH of the retargeted Mixamo rig re-imports with the same joint paths (0.1 mm); FBX
    re-imports as an armature with the same bones whose hands and feet follow the same paths
    within 1 mm."""
    from vidmocap_addon import export, retarget as addon_rt
    joints = walk_motion(N_FRAMES, fps=FPS, height_m=HEIGHT)
    source = _vidmocap_source(scene, joints)
    target = _mixamo_target(scene)
    addon_rt.retarget_scene(scene, source, target)
    mapping = addon_rt.resolve_mapping(target)
    frames = np.arange(1, N_FRAMES + 1)
    ends = [mapping[s] for s in ("forearm_l", "forearm_r", "shin_l", "shin_r")]
    want = _world_paths(scene, target, frames, ends)
    imported = _bvh_round_trip(scene, target, tmp_path / "mixamo.bvh")
    heads = [b.name for b in target.data.bones]
    # centimetres in the file, as in the rig's armature space: 0.01 cm = 0.1 mm
    assert np.abs(_world_paths(scene, imported, frames, heads, "head", armature_space=True)
                  - _world_paths(scene, target, frames, heads, "head", armature_space=True)
                  ).max() < 1e-2
    fbx = tmp_path / "mixamo.fbx"
    export.export_fbx(str(fbx), target, scene=scene)
    before = set(bpy.data.objects)
    # Blender's FBX importer shifts animation by anim_offset frames (1 by default)
    bpy.ops.import_scene.fbx(filepath=str(fbx), anim_offset=0.0)
    arms = [o for o in set(bpy.data.objects) - before if o.type == 'ARMATURE']
    assert len(arms) == 1
    fbx_rig = arms[0]
    assert {b.name for b in fbx_rig.data.bones} == set(heads)
    got = _world_paths(scene, fbx_rig, frames, ends)
    assert np.abs(got - want).max() < 1e-3


def test_bad_targets_are_one_line_errors(scene):
    from core.errors import VidmocapError
    from vidmocap_addon import retarget as addon_rt
    source = _vidmocap_source(scene, walk_motion(4, fps=FPS, height_m=HEIGHT))
    bare = _armature(scene, "Bare", [("Bone", None, (0, 0, 0), (0, 0, 1), 0.0)])
    with pytest.raises(VidmocapError, match="'pelvis' is not mapped"):
        addon_rt.retarget_scene(scene, source, bare)
    with pytest.raises(VidmocapError, match="another armature"):
        addon_rt.retarget_scene(scene, source, source)
    with pytest.raises(VidmocapError, match="not a VidMocap armature"):
        addon_rt.retarget_scene(scene, bare, source)


@pytest.mark.slow
def test_generated_rigify_rig_follows_the_source(scene):
    """A generated Rigify rig (~20-40 s to generate here): its FK controls hang from MCH bones
    that follow other controls through constraints, so it takes the evaluated path. Its limbs
    (the ORG bones the deform bones follow) point where the source's point within 0.5 deg; with
    foot contact on, the planted feet hold within 1 cm."""
    from core.retarget import foot_contact as fc
    from vidmocap_addon import retarget as addon_rt
    joints = walk_motion(24, fps=FPS, height_m=HEIGHT)
    source = _vidmocap_source(scene, joints)
    _metarig(scene)
    bpy.ops.pose.rigify_generate()
    rig = next(o for o in scene.objects if o.type == 'ARMATURE' and "torso" in o.data.bones)
    mapping = addon_rt.resolve_mapping(rig)
    assert mapping["upper_arm_l"] == "upper_arm_fk.L"
    addon_rt.retarget_scene(scene, source, rig, foot_contact=True)
    assert rig.pose.bones["upper_arm_parent.L"]["IK_FK"] == 1.0
    frames = np.arange(1, len(joints) + 1)
    org = {slot: "ORG-" + mapping[slot].replace("_fk", "") for slot in LIMBS}
    assert _direction_error_deg(scene, source, rig, org, LIMBS[:4], frames) < 0.5
    feet = _world_paths(scene, rig, frames, ["ORG-shin.L", "ORG-shin.R"])
    contact = fc.clean_foot_contact(joints, FPS).contact
    assert fc.contact_drift(feet, contact).max() < 0.01


@pytest.fixture
def registered_ui():
    """The panel's classes registered (through the add-on when it lists retarget_ui)."""
    import vidmocap_addon
    from vidmocap_addon import panels, retarget_ui
    if retarget_ui in getattr(vidmocap_addon, "MODULES", ()):
        vidmocap_addon.register()
        yield
        vidmocap_addon.unregister()
        return
    classes = panels.CLASSES + retarget_ui.CLASSES
    for cls in classes:
        bpy.utils.register_class(cls)
    retarget_ui.after_register()
    yield
    retarget_ui.before_unregister()
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)


def test_panel_operators(scene, registered_ui, tmp_path):
    """Pick source and target (the mapping fills itself), edit it, save and load a preset,
    retarget twice (one Action), export both armatures; greyed-out buttons say why."""
    source = _vidmocap_source(scene, walk_motion(12, fps=FPS, height_m=HEIGHT))
    target = _mixamo_target(scene)
    settings = scene.vidmocap_retarget
    assert not bpy.ops.vidmocap.retarget.poll()
    settings.source = source
    settings.target = target
    by_slot = {item.slot: item for item in settings.mapping}
    assert by_slot["thigh_l"].bone == "mixamorig:LeftUpLeg"
    by_slot["head"].bone = ""
    preset = tmp_path / "rig.json"
    assert bpy.ops.vidmocap.retarget_preset_save(filepath=str(preset)) == {'FINISHED'}
    settings.mapping.clear()
    assert bpy.ops.vidmocap.retarget_preset_load(filepath=str(preset)) == {'FINISHED'}
    assert {item.slot: item.bone for item in settings.mapping}["head"] == ""
    settings.foot_contact = False
    assert bpy.ops.vidmocap.retarget() == {'FINISHED'}
    assert bpy.ops.vidmocap.retarget() == {'FINISHED'}
    assert len([a for a in bpy.data.actions if a.name.endswith("_on_Mixamo")]) == 1
    assert target.animation_data.action.name == "VidMocap_walk_on_Mixamo"
    for which in ('SOURCE', 'TARGET'):
        bvh, fbx = tmp_path / f"{which}.bvh", tmp_path / f"{which}.fbx"
        assert bpy.ops.vidmocap.export_bvh(filepath=str(bvh), which=which) == {'FINISHED'}
        assert bpy.ops.vidmocap.export_fbx(filepath=str(fbx), which=which) == {'FINISHED'}
        assert bvh.stat().st_size > 0 and fbx.stat().st_size > 0
    # a mapping naming a missing bone is a one-line report, not a traceback
    {item.slot: item for item in settings.mapping}["neck"].bone = "NoSuchBone"
    with pytest.raises(RuntimeError, match="NoSuchBone"):
        bpy.ops.vidmocap.retarget()


def save_character_blend(scene, path):
    """Save a copy of the open file with the Mixamo target, a mesh parented to it ("Body") and a
    lamp added to ``scene``, as a character .blend for ``--retarget``; returns ``path``."""
    rig = _mixamo_target(scene)
    body = bpy.data.objects.new("Body", bpy.data.meshes.new("Body"))
    scene.collection.objects.link(body)
    body.parent = rig
    lamp = bpy.data.objects.new("Lamp", bpy.data.lights.new("Lamp", 'POINT'))
    scene.collection.objects.link(lamp)
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    return path


def test_headless_load_retarget_export(scene, tmp_path):
    """What `--retarget FILE.blend:ARMATURE --fbx out.fbx` runs: append the rig (with the mesh
    parented to it) from a .blend, retarget, write FBX; bad names are one-line errors."""
    from core.errors import VidmocapError
    from vidmocap_addon import export, retarget as addon_rt
    blend = save_character_blend(scene, tmp_path / "character.blend")
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps = FPS
    source = _vidmocap_source(scene, walk_motion(12, fps=FPS, height_m=HEIGHT))
    target = export.load_armature(str(blend), "Mixamo", scene)
    assert {o.name for o in scene.objects} == {source.name, "Mixamo", "Body"}
    addon_rt.retarget_scene(scene, source, target)
    out = tmp_path / "out.fbx"
    export.export_fbx(str(out), target, scene=scene)
    assert out.stat().st_size > 0
    with pytest.raises(VidmocapError, match="no object 'Nope'"):
        export.load_armature(str(blend), "Nope", scene)
    with pytest.raises(VidmocapError, match="not an armature"):
        export.load_armature(str(blend), "Lamp", scene)
    with pytest.raises(VidmocapError, match="no such .blend"):
        export.load_armature(str(tmp_path / "missing.blend"), "Mixamo", scene)
    with pytest.raises(VidmocapError, match="must end in .fbx"):
        export.export_fbx(str(tmp_path / "out.obj"), target, scene=scene)
