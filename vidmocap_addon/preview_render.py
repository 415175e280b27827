"""A preview of the result: the keyed armature rendered from a second camera beside the clip.

``render_preview`` places (or reuses) a camera ``<armature>_preview_camera`` that sees the subject
from ``angle_deg`` around the vertical from the scene's camera (the solved one), renders a few
frames with the Workbench engine (fast, works in ``blender -b`` and with the bpy module) and lays
each clip frame beside its render on one PNG (core.io.preview_sheet). The preview camera stays in the
scene so the artist can render from it again; everything else is put back: the scene's camera,
frame, render and colour settings, and the colours of the body meshes.

What renders is the armature's body: the meshes deformed by it or parented to it (armature.py's
``VidMocap_<clip>_body``). An armature without one gets a temporary ``VidMocap_preview_body``
(an octahedron around every bone, deformed by it), removed again after the renders, as is the
temporary floor ``VidMocap_preview_floor`` under the subject.
"""

import math
import numbers
import os
import shutil
import tempfile

import bpy
import numpy as np
from mathutils import Matrix, Vector

from .core_access import core_module, vidmocap_error
from .quiet import held_output

PREVIEW_LENS_MM = 35.0
PREVIEW_SENSOR_MM = 36.0
FRAME_MARGIN = 1.2  # the subject spans at most 1 / 1.2 of the view across and up
ELEVATION_RANGE_DEG = (5.0, 35.0)
BODY_RGBA = (0.9, 0.3, 0.06, 1.0)
FLOOR_RGBA = (0.45, 0.47, 0.50, 1.0)
FLOOR_MARGIN_M = 4.0
TEMPORARY_BODY = "VidMocap_preview_body"
TEMPORARY_FLOOR = "VidMocap_preview_floor"
OCTAHEDRON_WIDTH = 0.18  # half-width of a bone's octahedron / bone length, as Blender draws bones
OCTAHEDRON_WAIST = 0.2  # where along the bone the octahedron is widest


def render_preview(scene, armature_obj, clip_path, out_png, *, frames=8, angle_deg=60.0,
                   resolution=(480, 270)):
    """Render ``armature_obj`` from a second camera and write a side-by-side sheet to ``out_png``.

    scene: the context's bpy Scene (bpy.context.scene), holding the armature; clip_path: the clip's movie file or image folder
    (core.io.video); frames: how many frames, spread evenly over the armature's keyed range (first
    and last included), or a sequence of scene frame numbers; angle_deg: the second camera's turn
    about the world Z axis through the pelvis path's centre, from the scene camera's position
    (from the front, world -Y, when the scene has no camera), counter-clockwise seen from above;
    resolution: (W, H) pixels of each render, and of each tile of the sheet.
    Scene frames map to clip frames through ``scene.active_clip`` (its frame_start and
    frame_offset, as armature.scene_frames keys them), else one to one.
    Returns {"frames": [clip frame numbers shown], "scene_frames": [...], "camera": name,
    "sheet_size": (W, H), "temporary_body": bool}. Raises VidmocapError, writing nothing, when
    no chosen frame is in the clip.
    """
    error = vidmocap_error()
    if scene != bpy.context.scene:
        raise error(f"preview: scene {scene.name!r} is not the context's scene")
    video = core_module("io.video").open_video(clip_path)
    chosen = _chosen_frames(scene, armature_obj, frames)
    offset = _clip_frame_offset(scene)
    pairs = [(f, f + offset) for f in chosen if 1 <= f + offset <= video.frame_count]
    if not pairs:
        raise error(f"{clip_path}: none of the scene frames {chosen[0]}-{chosen[-1]} is one of "
                    f"the clip's frames 1-{video.frame_count}")
    sheet = core_module("io.preview_sheet")
    saved = _SavedSettings(scene)
    body_objects = _bodies(scene, armature_obj)
    temporary_body = not body_objects
    temporary = []
    work = tempfile.mkdtemp(prefix="vidmocap-preview-")
    try:
        if temporary_body:
            body_objects = [_temporary_body(scene, armature_obj)]
            temporary.append(body_objects[0])
        joints = _posed_points(scene, armature_obj, [f for f, _v in pairs])
        pelvis = joints["pelvis"]
        # the centre of the pelvis path: the middle of its bounding box
        centre = 0.5 * (pelvis.min(axis=0) + pelvis.max(axis=0))
        camera = _place_preview_camera(scene, armature_obj, centre, joints["all"], angle_deg,
                                       resolution)
        temporary.append(_temporary_floor(scene, joints["all"]))
        for obj in body_objects:
            saved.set(obj, "color", BODY_RGBA)
        _workbench_settings(scene, saved, camera, resolution)
        renders = []
        for scene_frame, _video_frame in pairs:
            path = os.path.join(work, f"{scene_frame:06d}.png")
            scene.frame_set(scene_frame)
            scene.render.filepath = path
            with held_output():  # "Saved: '<temporary png>'"; EGL errors on the first render
                bpy.ops.render.render(write_still=True, scene=scene.name)
            renders.append(sheet.read_image(path))
    finally:
        saved.restore()
        for obj in temporary:
            _remove_object(obj)
        shutil.rmtree(work, ignore_errors=True)
    originals = _clip_frames(video, [v for _f, v in pairs])
    labels = [(f"frame {v}", f"view {angle_deg:+.0f} deg") for _f, v in pairs]
    size = sheet.compose_side_by_side(list(zip(originals, renders)), out_png, labels=labels,
                                      tile_size=tuple(resolution))
    return {"frames": [v for _f, v in pairs], "scene_frames": [f for f, _v in pairs],
            "camera": camera.name, "sheet_size": size, "temporary_body": temporary_body}


def _chosen_frames(scene, armature_obj, frames):
    """Scene frame numbers: ``frames`` itself, or that many spread over the keyed range."""
    if not isinstance(frames, numbers.Integral):
        chosen = sorted({int(f) for f in frames})
        if not chosen:
            raise vidmocap_error()("preview: no frames given")
        return chosen
    if frames < 1:
        raise vidmocap_error()(f"preview: frames must be at least 1, not {frames}")
    anim = armature_obj.animation_data
    if anim is not None and anim.action is not None:
        start, end = (int(round(v)) for v in anim.action.frame_range)
    else:
        start, end = scene.frame_start, scene.frame_end
    overlay = core_module("io.overlay")
    return [int(f) for f in overlay.contact_sheet_frames(np.arange(start, end + 1), frames)]


def _clip_frame_offset(scene):
    """clip frame - scene frame: frame_offset - frame_start + 1 of the active clip, else 0."""
    clip = scene.active_clip
    return 0 if clip is None else clip.frame_offset - clip.frame_start + 1


def _bodies(scene, armature_obj):
    """The scene's rendered meshes that the armature deforms or carries."""
    out = []
    for obj in scene.objects:
        if obj.type != 'MESH' or obj.hide_render:
            continue
        deformed = any(m.type == 'ARMATURE' and m.object == armature_obj for m in obj.modifiers)
        if deformed or obj.parent == armature_obj:
            out.append(obj)
    return out


def _root_bone(armature_obj):
    """The bone whose head is the pelvis: ``spine`` (core.body's root), else the first root."""
    bones = armature_obj.pose.bones
    if "spine" in bones:
        return bones["spine"]
    return next(b for b in bones if b.parent is None)


def _posed_points(scene, armature_obj, scene_frames):
    """{"pelvis": (F, 3), "all": (F * 2B, 3)} world metres: the root head, every bone's ends."""
    pelvis, points = [], []
    root = armature_obj.pose.bones.find(_root_bone(armature_obj).name)
    for frame in scene_frames:
        scene.frame_set(frame)
        evaluated = armature_obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
        world = np.array(evaluated.matrix_world)
        ends = np.array([[tuple(b.head), tuple(b.tail)] for b in evaluated.pose.bones])
        ends = ends.reshape(-1, 3)
        # x_world = M x_armature (homogeneous)
        ends = ends @ world[:3, :3].T + world[:3, 3]
        points.append(ends)
        pelvis.append(ends[2 * root])
    return {"pelvis": np.array(pelvis), "all": np.concatenate(points)}


def _place_preview_camera(scene, armature_obj, centre, points, angle_deg, resolution):
    """Create or move ``<armature>_preview_camera`` to see every point, looking at ``centre``."""
    name = f"{armature_obj.name}_preview_camera"
    data = bpy.data.cameras.get(name) or bpy.data.cameras.new(name)
    camera = bpy.data.objects.get(name)
    if camera is None:
        camera = bpy.data.objects.new(name, data)
    elif camera.data != data:
        camera.data = data
    if scene not in camera.users_scene:
        scene.collection.objects.link(camera)
    data.type = 'PERSP'
    data.lens = PREVIEW_LENS_MM
    data.sensor_width = PREVIEW_SENSOR_MM
    data.sensor_fit = 'AUTO'
    data.shift_x = data.shift_y = 0.0
    centre = np.asarray(centre, dtype=np.float64)
    reference = scene.camera if scene.camera is not None and scene.camera != camera else None
    if reference is not None:
        offset = np.array(reference.matrix_world.translation) - centre
    else:
        offset = np.array([0.0, -1.0, 0.2])  # the rest pose faces -Y
    horizontal = math.hypot(offset[0], offset[1])
    if horizontal < 1e-6:  # a camera straight above: look from the front instead
        offset, horizontal = np.array([0.0, -1.0, offset[2]]), 1.0
    elevation = math.degrees(math.atan2(offset[2], horizontal))
    elevation = math.radians(float(np.clip(elevation, *ELEVATION_RANGE_DEG)))
    # azimuth of the scene camera seen from the centre, turned by angle_deg about world Z
    azimuth = math.atan2(offset[1], offset[0]) + math.radians(angle_deg)
    direction = np.array([math.cos(elevation) * math.cos(azimuth),
                          math.cos(elevation) * math.sin(azimuth), math.sin(elevation)])
    # the camera looks down its -Z (towards the centre, -direction) with +Y up
    rotation = Vector((-direction).tolist()).to_track_quat('-Z', 'Y').to_matrix()
    axes = np.array(rotation)  # columns: camera X (right), Y (up), Z (back) in the world
    distance = _fitting_distance((points - centre) @ axes, resolution)
    eye = Vector((centre + distance * direction).tolist())
    camera.matrix_world = Matrix.Translation(eye) @ rotation.to_4x4()
    radius = float(np.linalg.norm(points - centre, axis=1).max())
    data.clip_start = max(0.01, 0.05 * (distance - radius))
    data.clip_end = 2.0 * (distance + radius) + 10.0
    return camera


def _fitting_distance(local, resolution):
    """How far back from the centre the camera must stand for every point to be in view.

    local: (N, 3) points relative to the centre in the camera's axes (x right, y up, z back);
    the camera at distance d sees a point at depth z' = d - z, inside the view when
    |x| <= z' tan(a_x) / m and |y| <= z' tan(a_y) / m (m = FRAME_MARGIN, a the half-views), so
    d = max over points of (m max(|x| / tan a_x, |y| / tan a_y) + z), and at least 0.3 m in front
    of every point.
    """
    w, h = resolution
    # sensor fit AUTO: the sensor width spans the larger side; tan(half-view) = (sensor / 2) / lens
    tan_wide = 0.5 * PREVIEW_SENSOR_MM / PREVIEW_LENS_MM
    tan_x, tan_y = (tan_wide, tan_wide * h / w) if w >= h else (tan_wide * w / h, tan_wide)
    x, y, z = np.abs(local[:, 0]), np.abs(local[:, 1]), local[:, 2]
    needed = FRAME_MARGIN * np.maximum(x / tan_x, y / tan_y) + z
    return float(max(needed.max(), (z + 0.3).max()))


def _mesh_object(scene, name, verts, faces):
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(verts, [], faces)
    mesh.update()
    obj = bpy.data.objects.new(name, mesh)
    scene.collection.objects.link(obj)
    return obj


def _temporary_body(scene, armature_obj):
    """An octahedron around every bone (rest pose), each weighted fully to its bone."""
    verts, faces, groups = [], [], {}
    for bone in armature_obj.data.bones:
        m = np.array(bone.matrix_local)
        head, tail = np.array(bone.head_local), np.array(bone.tail_local)
        x_axis, z_axis = m[:3, 0], m[:3, 2]
        length = float(np.linalg.norm(tail - head))
        waist = head + OCTAHEDRON_WAIST * (tail - head)
        r = OCTAHEDRON_WIDTH * length
        start = len(verts)
        ring = [waist + r * (sx * x_axis + sz * z_axis)
                for sx, sz in ((1, 0), (0, 1), (-1, 0), (0, -1))]
        verts.extend(tuple(p) for p in [head, tail, *ring])
        for k in range(4):
            a, b = start + 2 + k, start + 2 + (k + 1) % 4
            faces.append((start, b, a))
            faces.append((start + 1, a, b))
        groups[bone.name] = list(range(start, start + 6))
    body = _mesh_object(scene, TEMPORARY_BODY, verts, faces)
    body.parent = armature_obj
    body.matrix_parent_inverse = Matrix.Identity(4)
    for bone_name, indices in groups.items():
        body.vertex_groups.new(name=bone_name).add(indices, 1.0, 'REPLACE')
    body.modifiers.new("Armature", 'ARMATURE').object = armature_obj
    return body


def _temporary_floor(scene, points):
    """A floor rectangle at Z = 0 under every point, FLOOR_MARGIN_M wider on each side."""
    lo = points[:, :2].min(axis=0) - FLOOR_MARGIN_M
    hi = points[:, :2].max(axis=0) + FLOOR_MARGIN_M
    verts = [(lo[0], lo[1], 0.0), (hi[0], lo[1], 0.0), (hi[0], hi[1], 0.0), (lo[0], hi[1], 0.0)]
    floor = _mesh_object(scene, TEMPORARY_FLOOR, verts, [(0, 1, 2, 3)])
    floor.color = FLOOR_RGBA
    return floor


def _remove_object(obj):
    mesh = obj.data
    bpy.data.objects.remove(obj, do_unlink=True)
    if mesh is not None and mesh.users == 0:
        bpy.data.meshes.remove(mesh)


class _SavedSettings:
    """Remembers attributes before they are changed; ``restore`` puts them back, last first."""

    def __init__(self, scene):
        self.scene = scene
        self.frame = scene.frame_current
        self._values = []

    def set(self, owner, attribute, value):
        old = getattr(owner, attribute)
        if hasattr(old, "__len__") and not isinstance(old, str):
            old = tuple(old)  # a copy, not a live view of the property
        self._values.append((owner, attribute, old))
        setattr(owner, attribute, value)

    def restore(self):
        for owner, attribute, value in reversed(self._values):
            setattr(owner, attribute, value)
        self._values.clear()
        self.scene.frame_set(self.frame)


def _workbench_settings(scene, saved, camera, resolution):
    """Workbench, Standard colours, RGBA PNG with a transparent background, object colours."""
    render, shading = scene.render, scene.display.shading
    saved.set(scene, "camera", camera)
    for owner, attribute, value in (
            (render, "engine", 'BLENDER_WORKBENCH'),
            (render, "resolution_x", int(resolution[0])),
            (render, "resolution_y", int(resolution[1])),
            (render, "resolution_percentage", 100),
            (render, "pixel_aspect_x", 1.0), (render, "pixel_aspect_y", 1.0),
            (render, "use_border", False),
            (render, "film_transparent", True),
            (render, "filepath", render.filepath),
            (render.image_settings, "file_format", 'PNG'),
            (render.image_settings, "color_mode", 'RGBA'),
            (render.image_settings, "color_depth", '8'),
            (scene.view_settings, "view_transform", 'Standard'),
            (scene.view_settings, "look", 'None'),
            (scene.view_settings, "exposure", 0.0),
            (scene.view_settings, "gamma", 1.0),
            (scene.display, "render_aa", 'FXAA'),
            (shading, "light", 'STUDIO'),
            (shading, "color_type", 'OBJECT'),
            (shading, "show_shadows", True),
            (shading, "show_object_outline", True),
            (shading, "show_cavity", False)):
        saved.set(owner, attribute, value)


def _clip_frames(video, numbers):
    """The clip's frames ``numbers`` (ascending) as (H, W, 3) uint8 BGR, streamed once."""
    wanted = set(numbers)
    images = {n: image for n, image in video.frames(min(numbers), max(numbers)) if n in wanted}
    return [images[n] for n in numbers]
