"""Per-clip settings and state, stored on the clip itself (``clip.vidmocap``) so they save with it."""

import bpy
from bpy.props import BoolProperty, FloatProperty, IntProperty, PointerProperty, StringProperty

from .core_access import skeleton_model

HEIGHT_MIN_M, HEIGHT_MAX_M = skeleton_model().HEIGHT_RANGE_M  # the solve's own limits


class VIDMOCAP_PG_clip(bpy.types.PropertyGroup):
    """Settings of one clip. The camera itself is the clip's own ``tracking.camera``."""

    height_m: FloatProperty(
        name="Subject Height", description="Standing height of the person in the clip",
        default=1.75, min=HEIGHT_MIN_M, max=HEIGHT_MAX_M, unit='LENGTH', precision=3)
    estimate_focal: BoolProperty(
        name="Estimate Focal Length",
        description="Estimate the focal length from the clip (bone lengths that stay constant); "
                    "off: use the clip camera's focal length and sensor width",
        default=True)
    foot_contact: BoolProperty(
        name="Foot Contact",
        description="Build Skeleton pins each planted foot: no sliding, no sinking into the "
                    "floor while it stands (knees and ankles move; hips, trunk and hands are "
                    "left alone). Off: the raw solve",
        default=True)
    use_detector: BoolProperty(
        name="Landmark Model",
        description="Track Joints fuses the learned landmark model with the paper's tracker; "
                    "off: the paper's Kalman and morph-block tracker alone",
        default=True)
    fast_tracking: BoolProperty(
        name="Fast Tracking",
        description="With the landmark model: run it on every other frame only, the frames "
                    "between fused from its answers either side (about 1.4x faster; a little "
                    "less accurate on fast motion and where people cross)",
        default=False)
    lost_below: FloatProperty(
        name="Disable Below", description="Tracked markers whose confidence is below this are "
                                          "written disabled (the tracker lost the joint there)",
        default=0.3, min=0.0, max=1.0)
    # The last tracking run: {"frames": [clip frames], "confidence": [[16 floats] per frame],
    # "keyframes": {clip frame: {joint: [x, y]}}} (JSON). Written by Track Joints only.
    track_state: StringProperty(options={'HIDDEN'})
    track_revision: IntProperty(options={'HIDDEN'})
    status: StringProperty(name="Status", options={'SKIP_SAVE'})
    estimated_focal_mm: FloatProperty(name="Estimated Focal Length", unit='CAMERA', default=0.0)


CLASSES = (VIDMOCAP_PG_clip,)


def after_register():
    bpy.types.MovieClip.vidmocap = PointerProperty(type=VIDMOCAP_PG_clip)


def before_unregister():
    del bpy.types.MovieClip.vidmocap
