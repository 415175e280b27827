"""Set up Blender's window for the README screenshot of the VidMocap tab (run in a real GUI).

    /work/shared/tools/blender-chroot shot docs/panel.png 40 --python scripts/screenshot_setup.py

Renders a generated walking clip into /tmp/vidmocap-screenshot, registers the add-on from this
checkout and opens the clip in a Clip Editor that fills the main area. Then it uses the buttons
as an artist would: Add Joint Markers, the markers dragged onto the person (here: set from the
clip's markers.json), Track Joints (the modal operator, with its progress bar), Build Skeleton
(with the clip's true camera). Finally it shows a tracked frame and opens the sidebar on the
VidMocap tab (a click through xdotool, which the chroot has), so the panel, the markers and the
skeleton overlay show. Each step is logged to /tmp/vidmocap-screenshot/steps.log.

Track Joints runs as users get it, with the landmark model: Blender's Python gets the OpenCV
wheel the extension ships (the manifest's linux x64 one, which scripts/build_extension.py fetches
into build/wheels), unpacked into /tmp, because Debian's OpenCV in the chroot cannot read the
model's TFLite file. The model itself is the chroot user's (fetch it on the host with
`python -m core model fetch` and copy ~/.cache/vidmocap/ to the chroot's /root/.cache/).
"""

import glob
import json
import os
import re
import subprocess
import sys
import zipfile

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)


def extension_opencv():
    """Unpack the extension's linux x64 OpenCV wheel into /tmp and put it first on sys.path;
    returns the wheel's file name. Exits with one line if build/wheels does not have it."""
    with open(os.path.join(REPO, "blender_manifest.toml"), encoding="utf-8") as f:
        name = re.search(r"opencv_python_headless-[^\"/]*manylinux[^\"/]*x86_64\.whl", f.read())[0]
    found = glob.glob(os.path.join(REPO, "build", "wheels", "linux-x64", "*", name))
    if not found:
        sys.exit(f"screenshot_setup: {name} is not in build/wheels/linux-x64/*/: run "
                 "scripts/build_extension.py (or pip download it there) first")
    target = os.path.join("/tmp", "vidmocap-screenshot-opencv", name[:-len(".whl")])
    if not os.path.isdir(os.path.join(target, "cv2")):
        with zipfile.ZipFile(found[0]) as wheel:
            wheel.extractall(target)
    sys.path.insert(0, target)
    return name


OPENCV_WHEEL = extension_opencv()

import bpy  # noqa: E402

import vidmocap_addon  # noqa: E402
from core.io.formats import read_markers  # noqa: E402
from core.sample import render_case  # noqa: E402
from vidmocap_addon import clip_data, pipeline  # noqa: E402

FOLDER = "/tmp/vidmocap-screenshot"
SHOWN_FRAME = 6
# Tabs run down the sidebar's right edge from its top, in registration order, VidMocap last; its
# place below the top, measured on the 1600 x 900 factory layout of Blender 4.3
TAB_OFFSET_PX = 287


def log(text):
    with open(os.path.join(FOLDER, "steps.log"), "a", encoding="utf-8") as f:
        f.write(text + "\n")


def clip_editor():
    window = bpy.context.window_manager.windows[0]
    area = max(window.screen.areas, key=lambda a: a.width * a.height)
    return window, area


def override():
    window, area = clip_editor()
    main = next(r for r in area.regions if r.type == 'WINDOW')
    return bpy.context.temp_override(window=window, area=area, region=main)


def open_clip():
    render_case(FOLDER, motion="walk", n_frames=14, image_size=(480, 270), seed=3)
    open(os.path.join(FOLDER, "steps.log"), "w").close()
    import cv2

    from core.tracks.landmarks.blazepose import tflite_unsupported
    log(f"opencv: {cv2.__version__} from {OPENCV_WHEEL} ({os.path.dirname(cv2.__file__)}); "
        f"reads the landmark model: {tflite_unsupported() or 'yes'}")
    clip = pipeline.load_clip(os.path.join(FOLDER, "clip.mp4"), "walk")
    window, area = clip_editor()
    area.type = 'CLIP_EDITOR'
    space = area.spaces.active
    space.clip = clip
    space.mode = 'TRACKING'
    space.show_region_ui = True
    space.show_marker_search = False
    space.show_track_path = False
    window.scene.frame_start, window.scene.frame_end = 1, clip.frame_duration
    window.scene.frame_current = 1
    bpy.app.timers.register(lambda: mark_and_track(clip), first_interval=0.5)
    return None


def mark_and_track(clip):
    with override():
        log(f"add_joint_markers: {bpy.ops.vidmocap.add_joint_markers()}")
    markers = read_markers(os.path.join(FOLDER, "markers.json"))
    clip_data.place_markers(clip, markers.frame, markers.xy)  # the artist's drag
    camera = json.load(open(os.path.join(FOLDER, "gt.json"), encoding="utf-8"))["camera"]
    clip.vidmocap.estimate_focal = False
    # the sensor first: Blender keeps the focal length in pixels, so mm follow the sensor width
    clip.tracking.camera.sensor_width = camera["sensor_width_mm"]
    clip.tracking.camera.focal_length = camera["focal_mm"]
    with override():
        log(f"track_joints (invoke): {bpy.ops.vidmocap.track_joints('INVOKE_DEFAULT')}")
    bpy.app.timers.register(lambda: build_when_tracked(clip), first_interval=0.5)
    return None


def build_when_tracked(clip):
    if clip.vidmocap.status.startswith("Tracking"):
        log(f"  {clip.vidmocap.status}")
    if not clip.vidmocap.status.startswith(("Tracked", "Stopped")):
        return 0.5  # poll again
    log(f"track_joints done: {clip.vidmocap.status}")
    status = clip.vidmocap.status
    with override():
        log(f"build_skeleton: {bpy.ops.vidmocap.build_skeleton()} {clip.vidmocap.status}")
    clip.vidmocap.status = status
    window, _area = clip_editor()
    window.scene.frame_current = SHOWN_FRAME  # assigned, so the Clip Editor is told
    bpy.app.timers.register(frame_person, first_interval=0.5)
    return None


def frame_person():
    """Zoom onto the person, then click the sidebar's VidMocap tab."""
    window, area = clip_editor()
    with override():
        # 2.5 screen pixels per clip pixel: the 270-pixel-high clip fills the editor's height
        log(f"zoom: {bpy.ops.clip.view_zoom_ratio(ratio=2.5)}")
    sidebar = next(r for r in area.regions if r.type == 'UI')
    x = sidebar.x + sidebar.width - 12
    y = window.height - (sidebar.y + sidebar.height) + TAB_OFFSET_PX
    # Region.active_panel_category is read-only before Blender 4.4, hence the click; the splash
    # screen is still open and would take it, so close that first (Esc)
    subprocess.Popen(["xdotool", "mousemove", str(x), str(y), "sleep", "0.3", "key", "Escape",
                      "sleep", "0.5", "click", "1", "sleep", "0.3", "mousemove", "10", "450"])
    log("shown")
    return None


def start():
    vidmocap_addon.register()
    bpy.app.timers.register(open_clip, first_interval=0.2)
    return None


bpy.app.timers.register(start, first_interval=0.5)
