"""The skeleton drawn over the Clip Editor: a line per bone between the joint markers.

Bones are coloured by side (the person's left blue, right red, centre yellow) and drawn faint where
either end is a disabled (lost) marker or has no marker on this frame; a ring marks every joint
whose tracking confidence on this frame is below 0.5 (orange) or below the clip's ``lost_below``
(red). Drawn in region pixels through the main region's view2d, which the Clip Editor sets to the
clip's normalised frame (0..1 across, the markers' own coordinates) while it draws.
"""

import math

import bpy
import gpu
from gpu_extras.batch import batch_for_shader

from . import clip_data
from .core_access import skeleton_model

_handle = None
_RING_SEGMENTS = 16
WEAK_CONFIDENCE = 0.5


def _marker_positions(clip, clip_frame):
    """{joint: ((x, y) normalised marker position, enabled, confidence)} on ``clip_frame``."""
    recorded = clip_data.confidence_lookup(clip).get(clip_frame)
    out = {}
    for j, name in enumerate(skeleton_model().JOINTS):
        track = clip.tracking.tracks.get(name)
        if track is None:
            continue
        marker = track.markers.find_frame(clip_frame, exact=False)
        if marker is None:
            continue
        exact = marker.frame == clip_frame
        if marker.is_keyed and exact:
            conf = 1.0
        else:
            conf = float(recorded[j]) if recorded is not None else 1.0
        enabled = exact and (marker.is_keyed or not marker.mute)
        out[name] = ((marker.co[0], marker.co[1]), enabled, conf)
    return out


def _lines(shader, coords, color, width, region):
    if not coords:
        return
    shader.uniform_float("viewportSize", (region.width, region.height))
    shader.uniform_float("lineWidth", width)
    shader.uniform_float("color", color)
    batch_for_shader(shader, 'LINES', {"pos": coords}).draw(shader)


def draw_skeleton():
    """SpaceClipEditor draw callback (POST_PIXEL)."""
    context = bpy.context
    space = context.space_data
    region = context.region
    clip = getattr(space, "clip", None)
    if clip is None or space.mode != 'TRACKING' or space.view != 'CLIP':
        return
    if clip.tracking.tracks.get(skeleton_model().JOINTS[0]) is None:
        return
    # the frame the editor shows (its clip user follows the scene frame on redraw notifiers)
    clip_frame = space.clip_user.frame_current - clip.frame_start + 1
    joints = _marker_positions(clip, clip_frame)
    to_region = region.view2d.view_to_region

    def point(name):
        x, y = to_region(*joints[name][0], clip=False)
        return (float(x), float(y))

    shader = gpu.shader.from_builtin('POLYLINE_UNIFORM_COLOR')
    gpu.state.blend_set('ALPHA')
    by_color = {}
    for bone, head, tail in skeleton_model().BONES:
        if head not in joints or tail not in joints:
            continue
        side = clip_data.side_of(bone)
        enabled = joints[head][1] and joints[tail][1]
        key = (side, enabled)
        by_color.setdefault(key, []).extend([point(head), point(tail)])
    for (side, enabled), coords in by_color.items():
        r, g, b = clip_data.SIDE_COLORS[side]
        _lines(shader, coords, (r, g, b, 0.9 if enabled else 0.3), 3.0 if enabled else 1.5, region)
    lost_below = clip.vidmocap.lost_below
    for level, color in ((WEAK_CONFIDENCE, (1.0, 0.6, 0.1, 0.9)),
                         (lost_below, (1.0, 0.1, 0.1, 1.0))):
        rings = []
        for name, (_xy, _enabled, conf) in joints.items():
            if conf < level:
                cx, cy = point(name)
                for k in range(_RING_SEGMENTS):
                    for s in (k, k + 1):
                        a = 2.0 * math.pi * s / _RING_SEGMENTS
                        rings.append((cx + 9.0 * math.cos(a), cy + 9.0 * math.sin(a)))
        _lines(shader, rings, color, 2.0, region)
    gpu.state.blend_set('NONE')


def after_register():
    global _handle
    _handle = bpy.types.SpaceClipEditor.draw_handler_add(draw_skeleton, (), 'WINDOW', 'POST_PIXEL')


def before_unregister():
    global _handle
    if _handle is not None:
        bpy.types.SpaceClipEditor.draw_handler_remove(_handle, 'WINDOW')
        _handle = None


CLASSES = ()
