"""Build Skeleton (solve + armature) and the whole clip -> .blend conversion used headless."""

import dataclasses
import os

import bpy
import numpy as np

from . import armature, clip_data, export, preview_render, retarget, tracking
from .core_access import core_module, vidmocap_error

SHEET_FRAMES = 4  # clip frames on the --sheet preview


def camera_spec(clip):
    """core CameraSpec from the clip's camera; no focal length when the clip asks to estimate it."""
    camera = core_module("camera")
    cam = clip.tracking.camera
    w, h = clip_data.clip_size(clip)
    # Blender's principal point in pixels has its origin at the bottom-left corner of the image
    px, py = cam.principal_point_pixels
    principal = (px - 0.5, h - py - 0.5)
    centred = abs(px - w / 2.0) < 1e-3 and abs(py - h / 2.0) < 1e-3
    spec = camera.CameraSpec(principal_point=None if centred else principal)
    if not clip.vidmocap.estimate_focal:
        spec.focal_mm = cam.focal_length
        spec.sensor_width_mm = cam.sensor_width
    return spec


def solve_clip(clip, *, progress=None):
    """Reconstruct the tracked joints of ``clip`` in 3D: a core Skeleton3D.

    With Estimate Focal Length on, the estimate is written to the clip's camera (as Blender's own
    camera solver does) and to ``clip.vidmocap.estimated_focal_mm``.
    """
    reconstruct = core_module("reconstruct")
    tracks = clip_data.read_tracks(clip)
    if len(tracks.frames) < 2:
        raise vidmocap_error()(f"clip {clip.name!r}: fewer than two frames have all 16 joint "
                               "markers (run Track Joints first)")
    settings = clip.vidmocap
    skeleton = reconstruct.solve(tracks, camera=camera_spec(clip), height_m=settings.height_m,
                                 progress=progress)
    if settings.estimate_focal:
        cam = clip.tracking.camera
        # f_mm = f_px * sensor_width_mm / (pixels across the sensor width = the larger side)
        focal_mm = skeleton.focal_px * cam.sensor_width / max(clip_data.clip_size(clip))
        settings.estimated_focal_mm = focal_mm
        cam.focal_length = focal_mm
    return skeleton


def clean_feet(skeleton, fps):
    """The skeleton with its planted feet pinned (core.foot_contact.clean_foot_contact on the
    world joints: no sliding, no sinking while a foot stands; only knees and ankles move).

    Returns a new Skeleton3D (camera-space xyz, as the solve's) whose extra also holds
    "foot_contact": {"contact": (F, 2) bool lists, left then right, "floor_z": planted ankle
    height, m}.
    """
    fc = core_module("foot_contact")
    result = fc.clean_foot_contact(armature.world_joints(skeleton), fps)
    world = skeleton.extra["world"]
    r = np.asarray(world["R_cam_to_world"], dtype=np.float64).reshape(3, 3)
    t = np.asarray(world["t_cam_to_world"], dtype=np.float64).reshape(3)
    # X_world = R X_cam + t  =>  X_cam = R^-1 (X_world - t)
    xyz = (result.joints - t) @ np.linalg.inv(r).T
    extra = dict(skeleton.extra, foot_contact={"contact": result.contact.tolist(),
                                               "floor_z": float(result.floor_z)})
    return dataclasses.replace(skeleton, xyz=xyz, extra=extra)


def build_skeleton(context, clip, *, progress=None):
    """Solve and create or update the clip's keyed armature; returns (armature object, the
    Skeleton3D keyed: after the foot-contact clean-up when the clip's Foot Contact is on)."""
    skeleton = solve_clip(clip, progress=progress)
    if clip.vidmocap.foot_contact:
        skeleton = clean_feet(skeleton, float(clip.fps or 30.0))
    obj = armature.build(context, clip, skeleton, height_m=clip.vidmocap.height_m)
    return obj, skeleton


def load_clip(path, name):
    """A MovieClip for a movie file or an image folder (its first image), named ``name``."""
    if os.path.isdir(path):
        video = core_module("video")
        images = sorted((f for f in os.listdir(path) if f.lower().endswith(video.IMAGE_EXTENSIONS)),
                        key=video._natural_key)
        if not images:
            raise vidmocap_error()(f"{path}: folder holds no images")
        path = os.path.join(path, images[0])
    if not os.path.exists(path):
        raise vidmocap_error()(f"{path}: no such clip")
    try:
        clip = bpy.data.movieclips.load(os.path.abspath(path))
    except RuntimeError as err:
        raise vidmocap_error()(f"{path}: Blender cannot open it ({err})") from None
    if clip.size[0] <= 0 or clip.size[1] <= 0:
        raise vidmocap_error()(f"{path}: Blender cannot read its frames")
    clip.name = name
    return clip


def reset_file():
    """Empty the open file of objects and data the conversion creates (one clip per .blend)."""
    for collection in (bpy.data.objects, bpy.data.meshes, bpy.data.armatures, bpy.data.cameras,
                       bpy.data.lights, bpy.data.materials, bpy.data.actions, bpy.data.movieclips):
        bpy.data.batch_remove(list(collection))


def _temporary_path(path):
    """A hidden file beside ``path`` with the same ending (exporters check it), folder made."""
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    return os.path.join(folder, f".tmp-{os.getpid()}-{os.path.basename(path)}")


def save_blend(path):
    """Save the open file as ``path`` atomically (a temporary file renamed into place)."""
    tmp = _temporary_path(path)
    try:
        bpy.ops.wm.save_as_mainfile(filepath=tmp, copy=True, compress=True)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def parse_rig_spec(spec):
    """(FILE.blend, ARMATURE) from ``--retarget FILE.blend:ARMATURE``; split after the last
    ".blend:", so drive letters and colons in object names are fine. Raises VidmocapError."""
    at = spec.lower().rfind(".blend:")
    if at < 0 or not spec[at + len(".blend:"):]:
        raise vidmocap_error()(f"--retarget {spec!r}: give FILE.blend:ARMATURE")
    return spec[:at + len(".blend")], spec[at + len(".blend:"):]


def _check_export_path(path, suffix):
    if not path.lower().endswith(suffix):
        raise vidmocap_error()(f"{path}: the file name must end in {suffix}")


def convert(context, clip_path, markers_path, out_blend, *, name=None, bvh_path=None,
            sheet_path=None, fbx_path=None, keyframes_path=None, tracks_path=None, height_m=None,
            focal_mm=None, sensor_mm=None, focal_px=None, foot_contact=True, rig=None,
            in_place=False, progress=None):
    """One clip + its frame-one markers -> a .blend with the keyed armature; optionally a sheet
    PNG of clip frames beside renders from a second camera (preview_render), the motion
    retargeted onto a rig from another .blend, and BVH / FBX files.

    tracks_path: a tracks.json of this clip (core tracker) to use instead of tracking it;
    foot_contact: pin planted feet (the VidMocap skeleton's, and the rig's when retargeting);
    rig: (FILE.blend, ARMATURE) to append and retarget onto (retarget.retarget_scene;
    in_place drops its root's horizontal travel); bvh_path / fbx_path: the retargeted rig when
    ``rig`` is given, else the VidMocap skeleton (BVH of the skeleton: core.bvh, Y up; of a rig:
    export.export_bvh, the rig's own space).

    Returns a summary dict: {"frames": n, "focal_px": f, "disabled": k, "planted": planted
    joint-frames of the feet (0 with foot_contact off), "target": rig object name or None,
    "skeleton": the keyed core.formats.Skeleton3D}.
    Raises VidmocapError for bad input. Every file is written under a temporary name and renamed
    into place only once all of them are written: a failure leaves none behind.
    """
    formats = core_module("formats")
    bvh = core_module("bvh") if bvh_path else None  # fail before any work, not after the .blend
    for path, suffix in ((bvh_path, ".bvh"), (fbx_path, ".fbx"), (sheet_path, ".png")):
        if path:
            _check_export_path(path, suffix)
    markers = formats.read_markers(markers_path)
    keyframes = formats.read_keyframes(keyframes_path) if keyframes_path else {}
    tracks = formats.read_tracks(tracks_path) if tracks_path else None
    reset_file()
    name = name or os.path.splitext(os.path.basename(os.path.normpath(clip_path)))[0]
    clip = load_clip(clip_path, name)
    size = clip_data.clip_size(clip)
    formats.check_marker_image_size(markers, size, markers_path)
    for frame, points in keyframes.items():
        formats.check_inside(points, size, keyframes_path, frame)
    settings = clip.vidmocap
    settings.foot_contact = foot_contact
    if height_m is not None:
        settings.height_m = height_m
    if focal_px is not None or focal_mm is not None:
        settings.estimate_focal = False
        cam = clip.tracking.camera
        if sensor_mm is not None:
            cam.sensor_width = sensor_mm
        # f_mm = f_px * sensor_width_mm / (pixels across the sensor width = the larger side)
        cam.focal_length = (focal_mm if focal_mm is not None
                            else focal_px * cam.sensor_width / max(size))
    clip_data.place_markers(clip, markers.frame - clip.frame_offset, markers.xy)
    for frame, points in keyframes.items():
        _place_keyframe(clip, frame - clip.frame_offset, points)
    if tracks is None:
        _frames, disabled = tracking.track_through(clip, progress=progress)
    elif tuple(tracks.image_size) != tuple(size):
        raise vidmocap_error()(f"{tracks_path}: tracks of a {tracks.image_size[0]}x"
                               f"{tracks.image_size[1]} clip, the clip is {size[0]}x{size[1]}")
    else:
        disabled = tracking.apply_tracks(clip, tracks)
    obj, skeleton = build_skeleton(context, clip)
    written = []  # (temporary path, final path)

    def write(path, writer):
        tmp = _temporary_path(path)
        written.append((tmp, path))
        writer(tmp)

    try:
        if sheet_path:  # the VidMocap body alone, before a rig joins the scene
            write(sheet_path, lambda path: preview_render.render_preview(
                context.scene, obj, clip_data.video_path(clip), path, frames=SHEET_FRAMES))
        target = None
        if rig:
            target = export.load_armature(rig[0], rig[1], context.scene)
            retarget.retarget_scene(context.scene, obj, target, in_place=in_place,
                                    foot_contact=foot_contact, view_layer=context.view_layer)
        if bvh_path and target is None:
            write(bvh_path, lambda path: bvh.write_bvh(path, skeleton,
                                                       fps=float(clip.fps or 30.0)))
        elif bvh_path:
            write(bvh_path, lambda path: export.export_bvh(path, target, scene=context.scene))
        if fbx_path:
            write(fbx_path, lambda path: export.export_fbx(
                path, obj if target is None else target, scene=context.scene))
        save_blend(out_blend)
        for tmp, path in written:
            os.replace(tmp, path)
    finally:
        for tmp, _path in written:
            if os.path.exists(tmp):
                os.unlink(tmp)
    contact = skeleton.extra.get("foot_contact")
    return {"frames": int(len(skeleton.frames)), "focal_px": float(skeleton.focal_px),
            "disabled": int(disabled),
            "planted": int(np.sum(contact["contact"])) if contact else 0,
            "target": target.name if target is not None else None, "skeleton": skeleton}


def _place_keyframe(clip, clip_frame, points):
    """Keyed markers for a subset of joints {joint: (x, y) pixels} on one clip frame."""
    tracks = clip_data.joint_tracks(clip)
    size = clip_data.clip_size(clip)
    for joint, xy in points.items():
        co = clip_data.co_from_pixels(np.asarray(xy, dtype=np.float64), size)
        tracks[joint].markers.insert_frame(clip_frame, co=tuple(co)).is_keyed = True
