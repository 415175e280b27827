"""Retarget and Export: a sub-panel of the VidMocap tab (Clip Editor) and the same in the 3D View.

Settings live on the scene (``scene.vidmocap_retarget``): the source (a VidMocap armature), the
target (any armature), the bone mapping as an editable list (filled automatically when the target
is picked; saved and loaded as JSON presets), root motion in place or not, foot contact on or off.
Operators stay thin: the work is in retarget.py and export.py.
"""


import bpy
from bpy.props import (BoolProperty, CollectionProperty, EnumProperty, IntProperty,
                       PointerProperty, StringProperty)
from bpy_extras.io_utils import ExportHelper, ImportHelper

from . import export, retarget
from .core_access import core_module, report_failure, skeleton_model


def _is_vidmocap(obj):
    return (obj is not None and obj.type == 'ARMATURE'
            and all(name in obj.data.bones for name, _h, _t in skeleton_model().BONES))


def _poll_source(_self, obj):
    return _is_vidmocap(obj)


def _poll_target(self, obj):
    return obj is not None and obj.type == 'ARMATURE' and obj != self.source


def mapping_of(settings):
    """{slot: bone} from the panel's list."""
    return {item.slot: item.bone for item in settings.mapping}


def fill_mapping(settings, mapping):
    settings.mapping.clear()
    for slot in core_module("retarget.bone_mapping").SLOTS:
        item = settings.mapping.add()
        item.slot = slot
        item.bone = mapping.get(slot, "")


def _target_changed(self, _context):
    if self.target is not None and self.target.type == 'ARMATURE':
        bm = core_module("retarget.bone_mapping")
        fill_mapping(self, bm.auto_map(b.name for b in self.target.data.bones))
    else:
        self.mapping.clear()


class VIDMOCAP_PG_bone_pair(bpy.types.PropertyGroup):
    slot: StringProperty(name="VidMocap", description="Part of the VidMocap skeleton")
    bone: StringProperty(name="Target Bone", description="The target bone this part drives "
                                                          "(empty: none)")


class VIDMOCAP_PG_retarget(bpy.types.PropertyGroup):
    source: PointerProperty(type=bpy.types.Object, poll=_poll_source, name="Source",
                            description="The VidMocap armature whose motion is transferred")
    target: PointerProperty(type=bpy.types.Object, poll=_poll_target, name="Target",
                            description="The armature that receives the motion",
                            update=_target_changed)
    mapping: CollectionProperty(type=VIDMOCAP_PG_bone_pair)
    active_index: IntProperty()
    in_place: BoolProperty(name="In Place", default=False,
                           description="Drop the horizontal travel of the root (keep its height "
                                       "and every rotation)")
    foot_contact: BoolProperty(name="Foot Contact", default=True,
                               description="Pin planted feet on the floor: no sliding, no "
                                           "sinking (hands and hips are left alone)")


def _settings(context):
    return context.scene.vidmocap_retarget


class VIDMOCAP_UL_bone_map(bpy.types.UIList):
    def draw_item(self, context, layout, _data, item, _icon, _active_data, _active_prop, _index):
        target = _settings(context).target
        split = layout.split(factor=0.38, align=True)
        split.label(text=item.slot)
        if target is not None and target.type == 'ARMATURE':
            split.prop_search(item, "bone", target.data, "bones", text="")
        else:
            split.prop(item, "bone", text="")


class VIDMOCAP_OT_retarget_auto_map(bpy.types.Operator):
    """Guess the bone mapping from the target's bone names (Rigify, metarig, Mixamo, Unreal, ...)"""
    bl_idname = "vidmocap.retarget_auto_map"
    bl_label = "Auto Map"
    bl_options = {'REGISTER', 'UNDO'}

    @classmethod
    def poll(cls, context):
        if _settings(context).target is None:
            cls.poll_message_set("Pick a target armature first")
            return False
        return True

    def execute(self, context):
        _target_changed(_settings(context), context)
        mapped = sum(1 for item in _settings(context).mapping if item.bone)
        self.report({'INFO'}, f"Mapped {mapped} of {len(_settings(context).mapping)} parts")
        return {'FINISHED'}


class VIDMOCAP_OT_retarget_preset_save(bpy.types.Operator, ExportHelper):
    """Save the bone mapping as a JSON preset"""
    bl_idname = "vidmocap.retarget_preset_save"
    bl_label = "Save Mapping"
    filename_ext = ".json"
    filter_glob: StringProperty(default="*.json", options={'HIDDEN'})

    @classmethod
    def poll(cls, context):
        if not _settings(context).mapping:
            cls.poll_message_set("There is no mapping yet: pick a target armature")
            return False
        return True

    def execute(self, context):
        try:
            core_module("retarget.bone_mapping").save_preset(self.filepath, mapping_of(_settings(context)))
        except Exception as err:  # noqa: BLE001 - reported in the status bar
            report_failure(self, err)
            return {'CANCELLED'}
        self.report({'INFO'}, f"Saved {self.filepath}")
        return {'FINISHED'}


class VIDMOCAP_OT_retarget_preset_load(bpy.types.Operator, ImportHelper):
    """Load a bone mapping from a JSON preset"""
    bl_idname = "vidmocap.retarget_preset_load"
    bl_label = "Load Mapping"
    bl_options = {'REGISTER', 'UNDO'}
    filename_ext = ".json"
    filter_glob: StringProperty(default="*.json", options={'HIDDEN'})

    def execute(self, context):
        try:
            mapping = core_module("retarget.bone_mapping").load_preset(self.filepath)
        except Exception as err:  # noqa: BLE001 - reported in the status bar
            report_failure(self, err)
            return {'CANCELLED'}
        fill_mapping(_settings(context), mapping)
        return {'FINISHED'}


class VIDMOCAP_OT_retarget(bpy.types.Operator):
    """Bake the source's motion onto the target armature into one Action (re-running replaces it)"""
    bl_idname = "vidmocap.retarget"
    bl_label = "Retarget"
    bl_options = {'REGISTER', 'UNDO'}

    @classmethod
    def poll(cls, context):
        settings = _settings(context)
        if settings.source is None:
            cls.poll_message_set("Pick the VidMocap armature as the source")
            return False
        if settings.target is None:
            cls.poll_message_set("Pick a target armature")
            return False
        if context.mode != 'OBJECT':
            cls.poll_message_set("Switch to Object Mode first")
            return False
        return True

    def execute(self, context):
        settings = _settings(context)
        try:
            mapping = mapping_of(settings) if settings.mapping else None
            action = retarget.retarget_scene(
                context.scene, settings.source, settings.target, mapping=mapping,
                in_place=settings.in_place, foot_contact=settings.foot_contact,
                view_layer=context.view_layer)
        except Exception as err:  # noqa: BLE001 - reported in the status bar
            report_failure(self, err)
            return {'CANCELLED'}
        self.report({'INFO'}, f"Retargeted onto {settings.target.name}: Action {action.name}")
        return {'FINISHED'}


_WHICH = (('SOURCE', "VidMocap Skeleton", "The VidMocap armature"),
          ('TARGET', "Retargeted Rig", "The target armature"))


def _export_object(context, which):
    settings = _settings(context)
    return settings.source if which == 'SOURCE' else settings.target


class _ExportBase:
    which: EnumProperty(name="Armature", items=_WHICH, default='SOURCE')

    @classmethod
    def poll(cls, context):
        settings = _settings(context)
        if settings.source is None and settings.target is None:
            cls.poll_message_set("Pick the source (or a retargeted target) armature first")
            return False
        return True

    def execute(self, context):
        obj = _export_object(context, self.which)
        if obj is None:
            self.report({'ERROR'}, "Pick that armature in the panel first")
            return {'CANCELLED'}
        try:
            self.write(self.filepath, obj, context.scene)
        except Exception as err:  # noqa: BLE001 - reported in the status bar
            report_failure(self, err)
            return {'CANCELLED'}
        self.report({'INFO'}, f"Wrote {self.filepath}")
        return {'FINISHED'}


class VIDMOCAP_OT_export_bvh(_ExportBase, bpy.types.Operator, ExportHelper):
    """Write the armature's animation as BVH (its own axes and units)"""
    bl_idname = "vidmocap.export_bvh"
    bl_label = "Export BVH"
    filename_ext = ".bvh"
    filter_glob: StringProperty(default="*.bvh", options={'HIDDEN'})

    @staticmethod
    def write(path, obj, scene):
        export.export_bvh(path, obj, scene=scene)


class VIDMOCAP_OT_export_fbx(_ExportBase, bpy.types.Operator, ExportHelper):
    """Write the armature (with its meshes) and its animation as FBX"""
    bl_idname = "vidmocap.export_fbx"
    bl_label = "Export FBX"
    filename_ext = ".fbx"
    filter_glob: StringProperty(default="*.fbx", options={'HIDDEN'})

    @staticmethod
    def write(path, obj, scene):
        export.export_fbx(path, obj, scene=scene)


def draw_retarget(layout, context):
    settings = _settings(context)
    col = layout.column()
    col.prop(settings, "source")
    col.prop(settings, "target")
    if settings.target is not None:
        row = layout.row()
        row.template_list("VIDMOCAP_UL_bone_map", "", settings, "mapping", settings,
                          "active_index", rows=6)
        row = layout.row(align=True)
        row.operator("vidmocap.retarget_auto_map", icon='AUTO')
        row.operator("vidmocap.retarget_preset_load", icon='FILEBROWSER', text="Load")
        row.operator("vidmocap.retarget_preset_save", icon='FILE_TICK', text="Save")
    row = layout.row()
    row.prop(settings, "in_place")
    row.prop(settings, "foot_contact")
    col = layout.column()
    col.scale_y = 1.3
    col.operator("vidmocap.retarget", icon='ARMATURE_DATA')
    box = layout.box()
    box.label(text="Export", icon='EXPORT')
    for which, label in (('SOURCE', "Skeleton"), ('TARGET', "Rig")):
        row = box.row(align=True)
        row.label(text=label)
        op = row.operator("vidmocap.export_bvh", text="BVH")
        op.which = which
        op = row.operator("vidmocap.export_fbx", text="FBX")
        op.which = which


class VIDMOCAP_PT_retarget_clip(bpy.types.Panel):
    bl_space_type = 'CLIP_EDITOR'
    bl_region_type = 'UI'
    bl_category = "VidMocap"
    bl_label = "Retarget and Export"
    bl_parent_id = "VIDMOCAP_PT_main"
    bl_options = {'DEFAULT_CLOSED'}

    def draw(self, context):
        draw_retarget(self.layout, context)


class VIDMOCAP_PT_retarget_view3d(bpy.types.Panel):
    bl_space_type = 'VIEW_3D'
    bl_region_type = 'UI'
    bl_category = "VidMocap"
    bl_label = "Retarget and Export"

    def draw(self, context):
        draw_retarget(self.layout, context)


CLASSES = (VIDMOCAP_PG_bone_pair, VIDMOCAP_PG_retarget, VIDMOCAP_UL_bone_map,
           VIDMOCAP_OT_retarget_auto_map, VIDMOCAP_OT_retarget_preset_save,
           VIDMOCAP_OT_retarget_preset_load, VIDMOCAP_OT_retarget, VIDMOCAP_OT_export_bvh,
           VIDMOCAP_OT_export_fbx, VIDMOCAP_PT_retarget_clip, VIDMOCAP_PT_retarget_view3d)


def after_register():
    bpy.types.Scene.vidmocap_retarget = PointerProperty(type=VIDMOCAP_PG_retarget)


def before_unregister():
    del bpy.types.Scene.vidmocap_retarget
