"""The VidMocap tab of the Clip Editor's sidebar."""

import textwrap

import bpy

from . import armature
from .operators import context_clip


class VIDMOCAP_PT_main(bpy.types.Panel):
    bl_space_type = 'CLIP_EDITOR'
    bl_region_type = 'UI'
    bl_category = "VidMocap"
    bl_label = "Video Motion Capture"

    def draw(self, context):
        layout = self.layout
        clip = context_clip(context)
        if clip is None:
            layout.label(text="Open a clip to start", icon='INFO')
            layout.template_ID(context.space_data, "clip", open="clip.open")
            return
        settings = clip.vidmocap
        camera = clip.tracking.camera

        box = layout.box()
        box.label(text="Camera", icon='CAMERA_DATA')
        box.prop(settings, "estimate_focal")
        col = box.column(align=True)
        col.active = not settings.estimate_focal
        col.prop(camera, "focal_length")
        col.prop(camera, "sensor_width")
        if settings.estimate_focal and settings.estimated_focal_mm > 0:
            box.label(text=f"Last estimate: {settings.estimated_focal_mm:.1f} mm")

        box = layout.box()
        box.label(text="Subject", icon='ARMATURE_DATA')
        box.prop(settings, "height_m")
        box.prop(settings, "foot_contact")

        col = layout.column(align=True)
        col.scale_y = 1.3
        col.operator("vidmocap.add_joint_markers", icon='TRACKER')
        col.operator("vidmocap.track_joints", icon='TRACKING_FORWARDS')
        col.operator("vidmocap.build_skeleton", icon='OUTLINER_OB_ARMATURE')
        layout.prop(settings, "use_detector")
        row = layout.row()
        row.active = settings.use_detector
        row.prop(settings, "fast_tracking")
        layout.prop(settings, "lost_below", slider=True)

        if settings.status:
            # wrap to the sidebar's width (about 8 pixels a character at UI scale 1, with the icon)
            width = max(16, int(context.region.width / (8 * context.preferences.view.ui_scale)) - 4)
            col = layout.column(align=True)
            for i, line in enumerate(textwrap.wrap(settings.status, width)):
                col.label(text=line, icon='INFO' if i == 0 else 'BLANK1')
        arm = bpy.data.objects.get(f"VidMocap_{armature.base_name(clip)}")
        if arm is not None:
            layout.label(text=f"Result: {arm.name}", icon='CHECKMARK')


CLASSES = (VIDMOCAP_PT_main,)
