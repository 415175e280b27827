"""Build Skeleton (solve + armature) and the whole clip -> .blend conversion used headless."""

import dataclasses
import os
import threading

import bpy
import numpy as np

from . import armature, clip_data, export, preview_render, retarget, tracking
from .quiet import held_output
from .core_access import core_module, vidmocap_error

SHEET_FRAMES = 4  # clip frames on the --sheet preview


def camera_spec(clip):
    """core CameraSpec from the clip's camera; no focal length when the clip asks to estimate it."""
    camera = core_module("skeleton.camera")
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


class _Stopped(Exception):
    """Raised in the worker's progress callback to stop the solve (SkeletonBuild.stop)."""


class SkeletonBuild:
    """One Build Skeleton run on ``clip``: read, solve, key, in three parts.

    The constructor reads everything from the clip (main thread); ``solve()`` runs the core's
    reconstruction and the foot-contact clean-up on that copy and touches no Blender data, so
    ``start()`` can run it in a worker thread while the modal operator shows ``progress`` and
    Esc calls ``stop()``; only ``finish(context)`` changes the file (the armature, its action,
    body and camera; the clip's estimated focal length). A run stopped, or never finished,
    leaves the file exactly as it was.
    """

    def __init__(self, clip):
        tracks = clip_data.read_tracks(clip)
        if len(tracks.frames) < 2:
            raise vidmocap_error()(f"clip {clip.name!r}: fewer than two frames have all 16 "
                                   "joint markers (run Track Joints first)")
        settings = clip.vidmocap
        self.clip_name = clip.name
        self.tracks = tracks
        self.camera = camera_spec(clip)
        self.height_m = settings.height_m
        self.estimate_focal = settings.estimate_focal
        self.foot_contact = settings.foot_contact
        self.fps = float(clip.fps or 30.0)
        self.progress = (0, 100, "starting")  # (done, total, message) of the solve, percent
        self.skeleton = None
        self._error = None
        self._stop = threading.Event()
        self._thread = None

    def _report(self, done, total, message=""):
        if self._stop.is_set():
            raise _Stopped
        self.progress = (done, total, message)

    def solve(self, *, progress=None):
        """Reconstruct (and with Foot Contact on, clean the feet) on this thread; sets
        ``skeleton``. ``progress``: callable(done, total, message) besides ``self.progress``."""
        solver = core_module("skeleton.solve")

        def report(done, total, message=""):
            self._report(done, total, message)
            if progress is not None:
                progress(done, total, message)
        skeleton = solver.solve(self.tracks, camera=self.camera, height_m=self.height_m,
                                 progress=report)
        if self.foot_contact:
            skeleton = clean_feet(skeleton, self.fps)
        self.skeleton = skeleton

    def start(self):
        """Run ``solve()`` in a worker thread (daemon: quitting Blender does not wait for it)."""
        def work():
            try:
                self.solve()
            except _Stopped:
                pass
            except Exception as err:  # noqa: BLE001 - handed to finish() on the main thread
                self._error = err
        self._thread = threading.Thread(target=work, name="vidmocap-build-skeleton", daemon=True)
        self._thread.start()

    @property
    def running(self):
        return self._thread is not None and self._thread.is_alive()

    def stop(self):
        """Drop the run: the worker stops at its next progress report (a fraction of a second
        into the solve's longest step); ``finish`` then refuses. The file is left as it was."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join()

    def finish(self, context):
        """Key the clip's armature from the solve (main thread): returns (armature object, the
        Skeleton3D keyed). With Estimate Focal Length on, the estimate is written to the clip's
        camera (as Blender's own camera solver does) and to ``estimated_focal_mm``. Raises the
        solve's error, or VidmocapError when the run was stopped or the clip is gone."""
        if self._thread is not None:
            self._thread.join()
        if self._error is not None:
            raise self._error
        if self._stop.is_set() or self.skeleton is None:
            raise vidmocap_error()("Build Skeleton was stopped: nothing was built")
        clip = bpy.data.movieclips.get(self.clip_name)
        if clip is None:
            raise vidmocap_error()(f"clip {self.clip_name!r} was removed while solving")
        if context.mode not in {'OBJECT', 'POSE'}:
            raise vidmocap_error()("Leave edit mode first: the armature is built in object mode")
        skeleton = self.skeleton
        if self.estimate_focal:
            cam = clip.tracking.camera
            # f_mm = f_px * sensor_width_mm / (pixels across the sensor width = the larger side)
            focal_mm = skeleton.focal_px * cam.sensor_width / max(clip_data.clip_size(clip))
            clip.vidmocap.estimated_focal_mm = focal_mm
            cam.focal_length = focal_mm
        obj = armature.build(context, clip, skeleton, height_m=self.height_m)
        return obj, skeleton


def solve_clip(clip, *, progress=None):
    """The clip's raw solve (no foot-contact clean-up), writing nothing: a core Skeleton3D."""
    run = SkeletonBuild(clip)
    run.foot_contact = False
    run.solve(progress=progress)
    return run.skeleton


def clean_feet(skeleton, fps):
    """The skeleton with its planted feet pinned (core.retarget.foot_contact.clean_foot_contact on the
    world joints: no sliding, no sinking while a foot stands; only knees and ankles move).

    Returns a new Skeleton3D (camera-space xyz, as the solve's) whose extra also holds
    "foot_contact": {"contact": (F, 2) bool lists, left then right, "floor_z": planted ankle
    height, m}.
    """
    fc = core_module("retarget.foot_contact")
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
    """Solve and create or update the clip's keyed armature, all on this thread (SkeletonBuild
    without a worker); returns (armature object, the Skeleton3D keyed: after the foot-contact
    clean-up when the clip's Foot Contact is on). progress: callable(done, total, message)."""
    run = SkeletonBuild(clip)
    run.solve(progress=progress)
    return run.finish(context)


def load_clip(path, name):
    """A MovieClip for a movie file or an image folder (its first image), named ``name``."""
    if os.path.isdir(path):
        video = core_module("io.video")
        images = sorted((f for f in os.listdir(path) if f.lower().endswith(video.IMAGE_EXTENSIONS)),
                        key=video._natural_key)
        if not images:
            raise vidmocap_error()(f"{path}: folder holds no images")
        path = os.path.join(path, images[0])
    if not os.path.exists(path):
        raise vidmocap_error()(f"{path}: no such clip")
    try:
        with held_output():  # an unreadable file makes the image loader print its own error
            clip = bpy.data.movieclips.load(os.path.abspath(path))
    except RuntimeError as err:
        raise vidmocap_error()(f"{path}: Blender cannot open it ({err})") from None
    # a file Blender cannot decode still loads, as a 256 x 256 clip of no frames
    if clip.frame_duration < 1 or clip.size[0] <= 0 or clip.size[1] <= 0:
        bpy.data.movieclips.remove(clip)
        raise vidmocap_error()(f"{path}: Blender cannot read its frames (not a movie or image "
                               "sequence it can decode)")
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
        with held_output():  # 'Saved copy as ".tmp-..."'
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
    ``rig`` is given, else the VidMocap skeleton (BVH of the skeleton: core.retarget.bvh, Y up; of a rig:
    export.export_bvh, the rig's own space).

    Returns a summary dict: {"frames": n, "focal_px": f, "disabled": k, "planted": planted
    joint-frames of the feet (0 with foot_contact off), "target": rig object name or None,
    "skeleton": the keyed core.io.formats.Skeleton3D}.
    Raises VidmocapError for bad input. Every file is written under a temporary name and renamed
    into place only once all of them are written: a failure leaves none behind.
    """
    bvh = core_module("retarget.bvh") if bvh_path else None  # fail before any work, not after the .blend
    for path, suffix in ((bvh_path, ".bvh"), (fbx_path, ".fbx"), (sheet_path, ".png")):
        if path:
            _check_export_path(path, suffix)
    tracks = core_module("io.formats").read_tracks(tracks_path) if tracks_path else None
    name = name or os.path.splitext(os.path.basename(os.path.normpath(clip_path)))[0]
    clip, markers, keyframes = _load_inputs(clip_path, markers_path, keyframes_path, name)
    size = clip_data.clip_size(clip)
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


def _load_inputs(clip_path, markers_path, keyframes_path, name):
    """(MovieClip named ``name`` in an emptied file, core Markers, keyframes {frame: points})
    once each is read and they agree (the markers' image size is the clip's, every keyframe
    point inside it). Raises VidmocapError naming the file."""
    formats = core_module("io.formats")
    markers = formats.read_markers(markers_path)
    keyframes = formats.read_keyframes(keyframes_path) if keyframes_path else {}
    reset_file()
    clip = load_clip(clip_path, name)
    size = clip_data.clip_size(clip)
    formats.check_marker_image_size(markers, size, markers_path)
    for frame, points in keyframes.items():
        formats.check_inside(points, size, keyframes_path, frame)
    return clip, markers, keyframes


def check_inputs(clip_path, markers_path, keyframes_path=None):
    """Read the clip (through Blender: it must decode its frames), the markers and the keyframes
    as ``convert`` does, then empty the file again. Raises VidmocapError naming the file; the
    headless command's check before any work."""
    try:
        _load_inputs(clip_path, markers_path, keyframes_path, "vidmocap-check")
    finally:
        reset_file()


def _place_keyframe(clip, clip_frame, points):
    """Keyed markers for a subset of joints {joint: (x, y) pixels} on one clip frame."""
    tracks = clip_data.joint_tracks(clip)
    size = clip_data.clip_size(clip)
    for joint, xy in points.items():
        co = clip_data.co_from_pixels(np.asarray(xy, dtype=np.float64), size)
        tracks[joint].markers.insert_frame(clip_frame, co=tuple(co)).is_keyed = True
