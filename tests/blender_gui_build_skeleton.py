"""Run by tests/test_blender_binary.py inside a GUI Blender (under Xvfb, with
--enable-event-simulate):

    blender --factory-startup --enable-event-simulate --python THIS -- REPO CASE OUT.json

Opens CASE/clip.mp4 in a Clip Editor, tracks it, then presses Build Skeleton as an artist does
(the modal operator), presses Esc while it solves, presses it again and lets it finish; writes
what the file held at each point to OUT.json and quits.
"""
import json
import os
import sys
import time

REPO, CASE, OUT = sys.argv[sys.argv.index("--") + 1:][:3]
sys.path.insert(0, REPO)

import bpy  # noqa: E402

import vidmocap_addon  # noqa: E402
from core.io.formats import read_markers  # noqa: E402
from vidmocap_addon import anim_compat, clip_data, pipeline  # noqa: E402

result = {"events": []}



def save():
    with open(OUT, "w") as f:
        json.dump(result, f)


def window_area():
    window = bpy.context.window_manager.windows[0]
    area = max(window.screen.areas, key=lambda a: a.width * a.height)
    return window, area


def override():
    window, area = window_area()
    region = next(r for r in area.regions if r.type == 'WINDOW')
    return bpy.context.temp_override(window=window, area=area, region=region)


def file_state():
    blocks = {kind: sorted(b.name for b in getattr(bpy.data, kind))
              for kind in ("objects", "armatures", "actions", "meshes", "cameras")}
    clip = bpy.data.movieclips["walk"]
    return {"blocks": blocks, "focal": clip.tracking.camera.focal_length,
            "estimated": clip.vidmocap.estimated_focal_mm}


def setup():
    vidmocap_addon.register()
    clip = pipeline.load_clip(os.path.join(CASE, "clip.mp4"), "walk")
    _window, area = window_area()
    area.type = 'CLIP_EDITOR'
    area.spaces.active.clip = clip
    with override():
        bpy.ops.vidmocap.add_joint_markers()
        markers = read_markers(os.path.join(CASE, "markers.json"))
        clip_data.place_markers(clip, markers.frame, markers.xy)
        # Build Skeleton is under test, not the tracker: the paper's tracker needs no model file
        # (the chroot does not share the user's model cache)
        clip.vidmocap.use_detector = False
        result["track"] = sorted(bpy.ops.vidmocap.track_joints())
    clip.vidmocap.estimate_focal = True
    result["before"] = file_state()
    with override():
        result["invoke_1"] = sorted(bpy.ops.vidmocap.build_skeleton('INVOKE_DEFAULT'))
    state["phase"] = "stop"
    state["since"] = time.monotonic()


state = {"phase": "setup"}


def tick():
    try:
        return step()
    except Exception as err:  # noqa: BLE001
        import traceback
        result["error"] = traceback.format_exc()
        save()
        bpy.ops.wm.quit_blender()
        return None


def step():
    clip = bpy.data.movieclips.get("walk")
    status = clip.vidmocap.status if clip else ""
    if not result["events"] or result["events"][-1][1] != status:
        result["events"].append([round(time.monotonic() - state.get("since", 0), 2), status])
    if state["phase"] == "setup":
        setup()
        return 0.05
    if state["phase"] == "stop":
        if status.startswith("Building skeleton"):
            with override():
                result["poll_while_running"] = bpy.ops.vidmocap.build_skeleton.poll()
            window, _area = window_area()
            window.event_simulate(type='ESC', value='PRESS')
            state["phase"] = "stopped"
        return 0.05
    if state["phase"] == "stopped":
        if "stopped" in status:
            result["after_stop"] = file_state()
            result["stop_status"] = status
            clip.vidmocap.estimate_focal = False  # the second run: the clip's own camera
            with override():
                result["invoke_2"] = sorted(bpy.ops.vidmocap.build_skeleton('INVOKE_DEFAULT'))
            state["phase"] = "finish"
        return 0.05
    if state["phase"] == "finish":
        if status.startswith("Keyed"):
            arm = bpy.data.objects["VidMocap_walk"]
            curves = anim_compat.fcurves(arm.animation_data.action)
            result["keyed_frames"] = sorted({int(k.co[0]) for c in curves
                                             for k in c.keyframe_points})
            result["after_finish"] = file_state()
            result["finish_status"] = status
            with override():
                result["poll_after"] = bpy.ops.vidmocap.build_skeleton.poll()
            save()
            bpy.ops.wm.quit_blender()
            return None
        return 0.05
    return None


bpy.app.timers.register(tick, first_interval=1.0)
