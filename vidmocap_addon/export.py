"""BVH and FBX files of an animated armature (the VidMocap skeleton or a retargeted rig).

Both run Blender's own exporters (io_anim_bvh, io_scene_fbx) on just that armature (and, for FBX,
the meshes parented to it), without touching the user's selection. The frame range is the
armature's Action's key range, else the scene's.
"""

import os

import bpy

from .core_access import vidmocap_error
from .quiet import held_output


def _frame_range(scene, obj):
    anim = obj.animation_data
    if anim is not None and anim.action is not None:
        first, last = anim.action.frame_range
        return int(round(first)), int(round(last))
    return scene.frame_start, scene.frame_end


def _check(path, obj, suffix):
    if obj is None or obj.type != 'ARMATURE':
        raise vidmocap_error()(f"{path}: only an armature can be exported")
    if not path.lower().endswith(suffix):
        raise vidmocap_error()(f"{path}: the file name must end in {suffix}")
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise vidmocap_error()(f"{path}: no such folder {folder!r}")


def _ensure_addon(module):
    import addon_utils
    loaded_default, loaded_state = addon_utils.check(module)
    if not loaded_state:
        addon_utils.enable(module, default_set=False)


def _run(path, operator, **override):
    try:
        with bpy.context.temp_override(**override), held_output():  # the exporters' progress
            result = operator()
    except RuntimeError as err:
        message = str(err).strip().splitlines()[-1] if str(err).strip() else "failed"
        raise vidmocap_error()(f"{path}: export failed ({message})") from None
    if 'FINISHED' not in result:
        raise vidmocap_error()(f"{path}: export was cancelled")


def export_bvh(path, obj, *, scene=None):
    """Write ``obj``'s animation as BVH (root location plus every bone's rotation, native
    rotation orders, metres times 1)."""
    _check(path, obj, ".bvh")
    scene = scene or bpy.context.scene
    _ensure_addon("io_anim_bvh")
    first, last = _frame_range(scene, obj)
    _run(path, lambda: bpy.ops.export_anim.bvh(
        filepath=path, check_existing=False, frame_start=first, frame_end=last,
        global_scale=1.0, rotate_mode='NATIVE', root_transform_only=False),
        object=obj, active_object=obj, selected_objects=[obj], scene=scene)


def export_fbx(path, obj, *, scene=None):
    """Write ``obj`` (with the meshes parented to it) and its baked animation as FBX."""
    _check(path, obj, ".fbx")
    scene = scene or bpy.context.scene
    _ensure_addon("io_scene_fbx")
    first, last = _frame_range(scene, obj)
    meshes = [child for child in obj.children_recursive if child.type == 'MESH']
    saved = (scene.frame_start, scene.frame_end)
    scene.frame_start, scene.frame_end = first, last
    try:
        _run(path, lambda: bpy.ops.export_scene.fbx(
            filepath=path, check_existing=False, use_selection=True,
            object_types={'ARMATURE', 'MESH'}, add_leaf_bones=False, bake_anim=True,
            bake_anim_use_all_bones=True, bake_anim_use_nla_strips=False,
            bake_anim_use_all_actions=False, bake_anim_force_startend_keying=True,
            bake_anim_step=1.0, bake_anim_simplify_factor=0.0),
            object=obj, active_object=obj, selected_objects=[obj] + meshes, scene=scene)
    finally:
        scene.frame_start, scene.frame_end = saved


def load_armature(blend_path, name, scene):
    """Append armature ``name`` (with the objects parented to it and its own parents) from a
    .blend into ``scene``;
    returns the new armature object. For the headless ``--retarget FILE.blend:ARMATURE``."""
    if not os.path.isfile(blend_path):
        raise vidmocap_error()(f"{blend_path}: no such .blend file")
    try:
        with bpy.data.libraries.load(blend_path, link=False) as (data_from, data_to):
            if name not in data_from.objects:
                raise vidmocap_error()(f"{blend_path}: no object {name!r}")
            names = list(data_from.objects)
            data_to.objects = list(names)
    except OSError as err:
        raise vidmocap_error()(f"{blend_path}: cannot read ({err})") from None
    target = data_to.objects[names.index(name)]
    loaded = [o for o in data_to.objects if o is not None]
    if target.type != 'ARMATURE':
        for obj in loaded:
            bpy.data.objects.remove(obj)
        raise vidmocap_error()(f"{blend_path}: object {name!r} is not an armature")
    # the rig, what hangs from it (its meshes) and what it hangs from (so it stays in place)
    keep = {target} | set(_ancestors(target)) | set(o for o in loaded if target in _ancestors(o))
    for obj in loaded:
        if obj in keep:
            scene.collection.objects.link(obj)
        else:
            bpy.data.objects.remove(obj)
    return target


def _ancestors(obj):
    out = []
    while obj.parent is not None:
        obj = obj.parent
        out.append(obj)
    return out
