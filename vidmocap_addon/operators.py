"""The three buttons of the VidMocap tab: Add Joint Markers, Track Joints, Build Skeleton.

Operators stay thin: the work is in clip_data, tracking and pipeline. They use the clip open in the
Clip Editor (elsewhere the scene's active clip), say in their poll message why they are greyed out,
and turn every failure into a report in the status bar.
"""

import time

import bpy

from . import clip_data, pipeline, tracking
from .core_access import report_failure, skeleton_model

_STEP_SECONDS = 0.08  # tracking time per modal step, so the UI stays responsive
_building = set()  # names of the clips whose modal Build Skeleton is solving


def context_clip(context):
    """The clip the buttons work on: the Clip Editor's, else the scene's active clip."""
    space = context.space_data
    if space is not None and space.type == 'CLIP_EDITOR':
        return space.clip
    return context.scene.active_clip if context.scene else None


def _poll_clip(cls, context):
    clip = context_clip(context)
    if clip is None:
        cls.poll_message_set("Open a clip in the Clip Editor first")
        return None
    # a file Blender cannot decode opens as a 256 x 256 clip of no frames
    if clip.frame_duration < 1 or clip.size[0] <= 0 or clip.size[1] <= 0:
        cls.poll_message_set("Blender cannot read this clip's frames")
        return None
    return clip


def _poll_joint_clip(cls, context, missing_message):
    """The context's clip if it has the 16 joint tracks; else None, with the poll message set
    (``missing_message`` when the joint tracks are missing)."""
    clip = _poll_clip(cls, context)
    if clip is None:
        return None
    if not all(clip.tracking.tracks.get(name) is not None for name in skeleton_model().JOINTS):
        cls.poll_message_set(missing_message)
        return None
    return clip


def _count(n, noun):
    """"1 frame", "14 frames": a count with its noun in the right number."""
    return f"{n} {noun}" if n == 1 else f"{n} {noun}s"


class VIDMOCAP_OT_add_joint_markers(bpy.types.Operator):
    """Add one track per joint at the current frame, laid out as a stick figure to drag onto the person"""
    bl_idname = "vidmocap.add_joint_markers"
    bl_label = "Add Joint Markers"
    bl_options = {'REGISTER', 'UNDO'}

    @classmethod
    def poll(cls, context):
        return _poll_clip(cls, context) is not None

    def execute(self, context):
        clip = context_clip(context)
        try:
            frame = context.scene.frame_current - clip.frame_start + 1
            for track in clip.tracking.tracks:
                track.select = False
            clip_data.place_markers(clip, frame, clip_data.default_layout(clip_data.clip_size(clip)))
        except Exception as err:  # noqa: BLE001 - every failure becomes a report
            report_failure(self, err)
            return {'CANCELLED'}
        clip.vidmocap.status = f"16 joint markers on frame {frame}: drag them onto the person"
        self.report({'INFO'}, clip.vidmocap.status)
        return {'FINISHED'}


class VIDMOCAP_OT_track_joints(bpy.types.Operator):
    """Track the 16 joints from the marked frame to the end of the clip (Esc stops and keeps what is tracked)"""
    bl_idname = "vidmocap.track_joints"
    bl_label = "Track Joints"
    bl_options = {'REGISTER', 'UNDO'}

    @classmethod
    def poll(cls, context):
        return _poll_joint_clip(cls, context, "Add Joint Markers first") is not None

    def execute(self, context):
        clip = context_clip(context)
        try:
            frames, disabled = tracking.track_through(clip)
        except Exception as err:  # noqa: BLE001
            report_failure(self, err)
            return {'CANCELLED'}
        self._report_done(clip, frames, disabled, stopped=False)
        return {'FINISHED'}

    def invoke(self, context, event):
        clip = context_clip(context)
        try:
            self._run = tracking.ClipTracking(clip)
        except Exception as err:  # noqa: BLE001
            report_failure(self, err)
            return {'CANCELLED'}
        if self._run.up_to_date:
            self._report_done(clip, 0, 0, stopped=False)
            return {'FINISHED'}
        if getattr(self._run, "notice", None):
            self.report({'WARNING'}, self._run.notice)
        self._clip_name = clip.name
        self._steps = self._run.steps()
        wm = context.window_manager
        wm.progress_begin(0, 100)
        self._timer = wm.event_timer_add(0.01, window=context.window)
        wm.modal_handler_add(self)
        return {'RUNNING_MODAL'}

    def modal(self, context, event):
        if event.type == 'ESC':
            return self._end(context, stopped=True)
        if event.type != 'TIMER':
            return {'PASS_THROUGH'}
        deadline = time.monotonic() + _STEP_SECONDS
        done = total = 0
        try:
            while time.monotonic() < deadline:
                done, total = next(self._steps)
        except StopIteration:
            return self._end(context, stopped=False)
        except Exception as err:  # noqa: BLE001
            report_failure(self, err)
            return self._end(context, stopped=True)
        clip = bpy.data.movieclips.get(self._clip_name)
        status = f"Tracking joints: frame {done}/{total} (Esc stops and keeps what is tracked)"
        context.window_manager.progress_update(int(100 * done / max(total, 1)))
        if context.workspace is not None:
            context.workspace.status_text_set(status)
        if clip is not None:
            clip.vidmocap.status = status
        if context.area is not None:
            context.area.tag_redraw()
        return {'RUNNING_MODAL'}

    def _end(self, context, *, stopped):
        wm = context.window_manager
        wm.event_timer_remove(self._timer)
        wm.progress_end()
        if context.workspace is not None:
            context.workspace.status_text_set(None)
        clip = bpy.data.movieclips.get(self._clip_name)
        if clip is None:
            self.report({'ERROR'}, "the clip was removed while tracking")
            return {'CANCELLED'}
        try:
            frames, disabled = self._run.finish()
        except Exception as err:  # noqa: BLE001
            report_failure(self, err)
            return {'CANCELLED'}
        self._report_done(clip, frames, disabled, stopped=stopped)
        if context.area is not None:
            context.area.tag_redraw()
        return {'FINISHED'}

    def _report_done(self, clip, frames, disabled, *, stopped):
        if frames == 0 and not stopped:
            text = "All frames tracked and no marker moved: nothing to re-track"
        else:
            text = (f"{'Stopped, kept' if stopped else 'Tracked'} {_count(frames, 'frame')}, "
                    f"{_count(disabled, 'joint-frame')} lost")
        clip.vidmocap.status = text
        self.report({'WARNING' if stopped or disabled else 'INFO'}, text)


class VIDMOCAP_OT_build_skeleton(bpy.types.Operator):
    """Reconstruct the tracked joints in 3D and create or update the clip's keyed armature and camera; Esc stops and leaves the scene as it was"""
    bl_idname = "vidmocap.build_skeleton"
    bl_label = "Build Skeleton"
    bl_options = {'REGISTER', 'UNDO'}

    @classmethod
    def poll(cls, context):
        clip = _poll_joint_clip(cls, context, "Add Joint Markers and Track Joints first")
        if clip is None:
            return False
        if len(clip.tracking.tracks[skeleton_model().JOINTS[0]].markers) < 2:
            cls.poll_message_set("Track Joints first: the joints have markers on one frame only")
            return False
        if context.mode not in {'OBJECT', 'POSE'}:
            cls.poll_message_set("Leave edit mode first")
            return False
        if clip.name in _building:
            cls.poll_message_set("Build Skeleton is running on this clip (Esc stops it)")
            return False
        return True

    def execute(self, context):
        clip = context_clip(context)
        wm = context.window_manager
        wm.progress_begin(0, 100)
        try:
            obj, skeleton = pipeline.build_skeleton(
                context, clip, progress=lambda done, total, message="": wm.progress_update(done))
        except Exception as err:  # noqa: BLE001
            report_failure(self, err)
            return {'CANCELLED'}
        finally:
            wm.progress_end()
        self._report_done(clip, skeleton)
        return {'FINISHED'}

    def invoke(self, context, event):
        clip = context_clip(context)
        try:
            self._run = pipeline.SkeletonBuild(clip)
        except Exception as err:  # noqa: BLE001
            report_failure(self, err)
            return {'CANCELLED'}
        self._run.start()
        _building.add(self._run.clip_name)
        wm = context.window_manager
        wm.progress_begin(0, 100)
        self._timer = wm.event_timer_add(0.1, window=context.window)
        wm.modal_handler_add(self)
        return {'RUNNING_MODAL'}

    def modal(self, context, event):
        if event.type == 'ESC':
            self._run.stop()
            self._end(context)
            self._set_status(context, "Build Skeleton stopped: the scene is as it was")
            self.report({'WARNING'}, "Build Skeleton stopped: the scene is as it was")
            return {'CANCELLED'}
        if event.type != 'TIMER':
            return {'PASS_THROUGH'}
        if self._run.running:
            done, _total, message = self._run.progress
            context.window_manager.progress_update(done)
            text = f"Building skeleton: {message} ({done} %; Esc stops and keeps the scene)"
            if context.workspace is not None:
                context.workspace.status_text_set(text)
            self._set_status(context, text)
            return {'RUNNING_MODAL'}
        self._end(context)
        try:
            _obj, skeleton = self._run.finish(context)
        except Exception as err:  # noqa: BLE001
            report_failure(self, err)
            self._set_status(context, str(err))
            return {'CANCELLED'}
        clip = bpy.data.movieclips.get(self._run.clip_name)
        self._report_done(clip, skeleton)
        if context.area is not None:
            context.area.tag_redraw()
        return {'FINISHED'}

    def cancel(self, context):  # the file is closed or Blender quits while solving
        self._run.stop()
        self._end(context)

    def _end(self, context):
        _building.discard(self._run.clip_name)
        wm = context.window_manager
        wm.event_timer_remove(self._timer)
        wm.progress_end()
        if context.workspace is not None:
            context.workspace.status_text_set(None)

    def _set_status(self, context, text):
        clip = bpy.data.movieclips.get(self._run.clip_name)
        if clip is not None:
            clip.vidmocap.status = text
        if context.area is not None:
            context.area.tag_redraw()

    def _report_done(self, clip, skeleton):
        text = (f"Keyed {len(skeleton.frames)} frames, focal "
                f"{clip.tracking.camera.focal_length:.1f} mm")
        source = skeleton.extra.get("focal", {}).get("source", "given")
        if source != "given":
            text += f" ({source})"
        contact = skeleton.extra.get("foot_contact")
        if contact:
            text += f", feet pinned on {sum(map(sum, contact['contact']))} planted foot-frames"
        clip.vidmocap.status = text
        self.report({'INFO'}, text)


CLASSES = (VIDMOCAP_OT_add_joint_markers, VIDMOCAP_OT_track_joints, VIDMOCAP_OT_build_skeleton)
