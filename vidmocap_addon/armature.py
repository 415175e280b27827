"""The result in the scene: one keyed armature per clip, a body mesh on it, the solved camera.

Names for a clip whose name (without extension) is N: armature object and data ``VidMocap_N``,
body mesh ``VidMocap_N_body``, camera ``VidMocap_N_camera``, Action ``N``. Building again updates
these same datablocks (rest pose, keys, camera), so there is never a second armature or Action.

Bones: the 15 of core.body.BONES with the same names. ``spine`` (pelvis -> chest) is the root;
every bone's parent is the bone ending at its head joint, and ``hip_l`` / ``hip_r`` (which start at
the pelvis) hang unconnected from ``spine``. Rest pose: the standing pose of
core.body.REST_POSE_UNIT (Z up, facing -Y, arms down) with the solved bone lengths; every bone's
local Z axis points forward (-Y). Keys: ``spine`` location and every bone's rotation_quaternion,
one key per frame, on the scene frames of the clip.
"""

import os

import bpy
import numpy as np
from mathutils import Matrix

from . import anim_compat, pose_math
from .core_access import skeleton_model, vidmocap_error

# Blender's camera looks down its -Z with +Y up; the core's camera space has y down, z forward.
CV_TO_BLENDER_CAMERA = np.diag([1.0, -1.0, -1.0])
BODY_RADIUS_RANGE_M = (0.025, 0.13)


def base_name(clip):
    return os.path.splitext(clip.name)[0]


def parent_bones():
    """{bone: parent bone or None} (see the module docstring)."""
    sk = skeleton_model()
    out = {}
    for name, head, _tail in sk.BONES:
        if head in sk.BONE_BY_TAIL:
            out[name] = sk.BONE_BY_TAIL[head][0]
        else:
            out[name] = None if name == "spine" else "spine"
    return out


def world_joints(skeleton):
    """(F, 16, 3) joints in Blender's world (Z up, floor at 0) from a core Skeleton3D."""
    world = skeleton.extra.get("world")
    if not world:
        raise vidmocap_error()("the reconstruction gave no world frame (extra['world'])")
    r = np.asarray(world["R_cam_to_world"], dtype=np.float64).reshape(3, 3)
    t = np.asarray(world["t_cam_to_world"], dtype=np.float64).reshape(3)
    # X_world = R X_cam + t
    return np.asarray(skeleton.xyz, dtype=np.float64) @ r.T + t


def solved_lengths(skeleton, world):
    """{bone: length, m}: the reconstruction's, else the median over the clip."""
    sk = skeleton_model()
    given = skeleton.extra.get("bone_lengths") or {}
    out = {}
    for name, head, tail in sk.BONES:
        if name in given:
            out[name] = float(given[name])
        else:
            a, b = world[:, sk.JOINT_INDEX[head]], world[:, sk.JOINT_INDEX[tail]]
            out[name] = float(np.median(np.linalg.norm(b - a, axis=-1)))
    return out


def rest_joints(lengths, height_m):
    """{joint: (3,) rest position, m}: REST_POSE_UNIT directions with the given bone lengths."""
    sk = skeleton_model()
    unit = {k: np.asarray(v, dtype=np.float64) for k, v in sk.REST_POSE_UNIT.items()}
    rest = {sk.ROOT_JOINT: unit[sk.ROOT_JOINT] * height_m}
    for name, head, tail in sk.BONES:
        direction = pose_math.unit(unit[tail] - unit[head])
        rest[tail] = rest[head] + direction * lengths[name]
    return rest


def _link(scene, obj):
    if obj.name not in scene.collection.objects and scene not in obj.users_scene:
        scene.collection.objects.link(obj)


def _object(name, data, scene):
    obj = bpy.data.objects.get(name)
    if obj is None:
        obj = bpy.data.objects.new(name, data)
    elif obj.data is not data:
        obj.data = data
    _link(scene, obj)
    return obj


def _set_rest_pose(context, obj, rest):
    """Rebuild the armature's bones in edit mode from {joint: rest position}."""
    sk = skeleton_model()
    parents = parent_bones()
    view_layer = context.view_layer
    previous = view_layer.objects.active
    if context.mode != 'OBJECT':
        bpy.ops.object.mode_set(mode='OBJECT')
    obj.hide_set(False)
    view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode='EDIT')
    try:
        bones = obj.data.edit_bones
        for bone in list(bones):
            bones.remove(bone)
        for name, head, tail in sk.BONES:
            bone = bones.new(name)
            bone.head = rest[head].tolist()
            bone.tail = rest[tail].tolist()
            bone.align_roll((0.0, -1.0, 0.0))
        for name, head, _tail in sk.BONES:
            if parents[name] is not None:
                bones[name].parent = bones[parents[name]]
                bones[name].use_connect = head in sk.BONE_BY_TAIL
    finally:
        bpy.ops.object.mode_set(mode='OBJECT')
        view_layer.objects.active = previous


def _body_mesh(name, obj, lengths):
    """A box around every bone (rest pose), weighted fully to it; returns the mesh object's data."""
    sk = skeleton_model()
    verts, faces, groups = [], [], {}
    quad_faces = ((0, 1, 2, 3), (7, 6, 5, 4), (0, 4, 5, 1),
                  (1, 5, 6, 2), (2, 6, 7, 3), (3, 7, 4, 0))
    for bone_name, _head, _tail in sk.BONES:
        bone = obj.data.bones[bone_name]
        m = np.array(bone.matrix_local)
        x_axis, z_axis = m[:3, 0], m[:3, 2]
        radius = float(np.clip(0.5 * sk.BLOCK_WIDTH_RATIO[bone_name] * lengths[bone_name],
                               *BODY_RADIUS_RANGE_M))
        start = len(verts)
        for end, taper in ((np.array(bone.head_local), 1.0), (np.array(bone.tail_local), 0.8)):
            r = radius * taper
            for sx, sz in ((1, 1), (-1, 1), (-1, -1), (1, -1)):
                verts.append(tuple(end + r * (sx * x_axis + sz * z_axis)))
        faces.extend(tuple(start + i for i in face) for face in quad_faces)
        groups[bone_name] = list(range(start, start + 8))
    mesh = bpy.data.meshes.get(name)
    if mesh is None:
        mesh = bpy.data.meshes.new(name)
    else:
        mesh.clear_geometry()
    mesh.from_pydata(verts, [], faces)
    mesh.update()
    return mesh, groups


def _attach_body(scene, obj, lengths, name):
    mesh, groups = _body_mesh(name, obj, lengths)
    body = _object(name, mesh, scene)
    body.parent = obj
    body.matrix_parent_inverse = Matrix.Identity(4)
    body.vertex_groups.clear()
    for bone_name, indices in groups.items():
        body.vertex_groups.new(name=bone_name).add(indices, 1.0, 'REPLACE')
    modifier = next((m for m in body.modifiers if m.type == 'ARMATURE'), None)
    if modifier is None:
        modifier = body.modifiers.new("Armature", 'ARMATURE')
    modifier.object = obj
    return body


def _camera(scene, clip, skeleton, name):
    """The solved camera: pose from the world frame, lens from the focal length, the clip behind."""
    data = bpy.data.cameras.get(name) or bpy.data.cameras.new(name)
    cam = _object(name, data, scene)
    w, h = clip.size
    side = max(w, h)
    data.sensor_fit = 'AUTO'
    data.sensor_width = clip.tracking.camera.sensor_width
    # f_mm = f_px * sensor_width_mm / (pixels across the sensor width = the larger side)
    data.lens = skeleton.focal_px * data.sensor_width / side
    cx, cy = np.asarray(skeleton.principal_point, dtype=np.float64)
    # shift in units of the larger side; +x moves the frame right, +y up (image y points down)
    data.shift_x = ((w - 1) / 2.0 - cx) / side
    data.shift_y = (cy - (h - 1) / 2.0) / side
    world = skeleton.extra["world"]
    r = np.asarray(world["R_cam_to_world"], dtype=np.float64).reshape(3, 3)
    t = np.asarray(world["t_cam_to_world"], dtype=np.float64).reshape(3)
    matrix = np.eye(4)
    matrix[:3, :3] = r @ CV_TO_BLENDER_CAMERA
    matrix[:3, 3] = t
    cam.matrix_world = Matrix(matrix.tolist())
    data.clip_end = max(100.0, 4.0 * float(np.linalg.norm(t)))
    data.show_background_images = True
    background = next((b for b in data.background_images if b.source == 'MOVIE_CLIP'), None)
    if background is None:
        background = data.background_images.new()
        background.source = 'MOVIE_CLIP'
    background.clip = clip
    background.alpha = 1.0
    if scene.camera is None or scene.camera.name.startswith("VidMocap_"):
        scene.camera = cam
    return cam


def scene_frames(clip, video_frames):
    """Scene frame numbers of the core's video frames (see clip_data for clip frames)."""
    return np.asarray(video_frames, dtype=np.int64) - clip.frame_offset + clip.frame_start - 1


def follow_clip(scene, clip):
    """The scene's frame range, rate and resolution follow the clip; the clip becomes active."""
    scene.frame_start = clip.frame_start
    scene.frame_end = clip.frame_start + clip.frame_duration - 1
    scene.render.fps = max(1, int(round(clip.fps or 30.0)))
    scene.render.fps_base = 1.0
    scene.render.resolution_x, scene.render.resolution_y = clip.size
    scene.render.resolution_percentage = 100
    scene.active_clip = clip


def build(context, clip, skeleton, *, height_m):
    """Create or update the clip's armature, body and camera from a core Skeleton3D.

    Returns the armature object. Keys every frame of ``skeleton.frames``.
    """
    sk = skeleton_model()
    scene = context.scene
    name = f"VidMocap_{base_name(clip)}"
    world = world_joints(skeleton)
    if not np.all(np.isfinite(world)):
        raise vidmocap_error()("the reconstruction has missing (NaN) joints; cannot key them")
    lengths = solved_lengths(skeleton, world)
    data = bpy.data.armatures.get(name) or bpy.data.armatures.new(name)
    obj = _object(name, data, scene)
    obj.matrix_world = Matrix.Identity(4)
    data.display_type = 'OCTAHEDRAL'
    obj.show_in_front = True
    _set_rest_pose(context, obj, rest_joints(lengths, height_m))
    for pose_bone in obj.pose.bones:
        pose_bone.rotation_mode = 'QUATERNION'
    rest = {b.name: np.array(b.matrix_local)[:3, :3] for b in data.bones}
    rotations = pose_math.pose_rotations(world, sk.JOINT_INDEX, sk.BONES, parent_bones(), rest)
    spine = data.bones["spine"]
    head_rest = np.array(spine.head_local)
    # a root bone's location is in its rest frame:
    # head = head_rest + M loc  =>  loc = M^T (p - head_rest)
    location = (world[:, sk.JOINT_INDEX[sk.ROOT_JOINT]] - head_rest) @ rest["spine"]
    frames = scene_frames(clip, skeleton.frames)
    action = anim_compat.assign_action(obj, base_name(clip))
    anim_compat.key_array(obj, action, 'pose.bones["spine"].location', frames, location, "spine")
    for bone_name, _head, _tail in sk.BONES:
        anim_compat.key_array(obj, action, f'pose.bones["{bone_name}"].rotation_quaternion',
                              frames, rotations[bone_name], bone_name)
    _attach_body(scene, obj, lengths, f"{name}_body")
    _camera(scene, clip, skeleton, f"{name}_camera")
    follow_clip(scene, clip)
    return obj
