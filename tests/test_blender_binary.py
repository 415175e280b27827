"""The extension in a real Blender binary: 4.3 (legacy animation API, Python 3.13) in the chroot.

Builds the Linux zip with scripts/build_extension.py, installs and enables it with
``blender --command extension install-file``, runs ``blender -b -c vidmocap run`` on a generated
clip, and reads the .blend back in the same Blender. Also runs the checkout's batch script.
Skipped when ../shared/tools/blender-chroot or its chroot (/opt/vidmocap-trixie) is absent.
The extension is removed again at the end, so the chroot's Blender is left as it was.
"""

import json
import os
import shutil
import subprocess
import sys
import zipfile

import pytest

from blender_chroot import ACTION_CURVES, MARKS, REPO, TOOL

pytestmark = MARKS
import core.sample as synthetic

N_FRAMES = 10
READ_BACK = """
import bpy, json, sys
""" + ACTION_CURVES + """
arm = bpy.data.objects["VidMocap_walk"]
action = arm.animation_data.action
curves = action_curves(action)
print("READBACK" + json.dumps({
    "version": list(bpy.app.version),
    "armatures": [o.name for o in bpy.data.objects if o.type == "ARMATURE"],
    "actions": [a.name for a in bpy.data.actions],
    "bones": sorted(b.name for b in arm.data.bones),
    "curves": len(curves),
    "key_frames": sorted({int(k.co[0]) for c in curves for k in c.keyframe_points}),
    "camera": bpy.context.scene.camera.name,
    "frame_range": [bpy.context.scene.frame_start, bpy.context.scene.frame_end],
}))
"""


# a Mixamo-named rig (1.1 x the VidMocap rest pose), built and saved by the 4.3 binary itself
# (a .blend from the bpy module's 5.0 would not open in 4.3)
MAKE_RIG = """
import sys
sys.path.insert(0, {repo!r})
import bpy
from core.body import REST_POSE_UNIT
p = {{k: tuple(1.1 * 1.75 * c for c in v) for k, v in REST_POSE_UNIT.items()}}
mid = tuple((a + b) / 2 for a, b in zip(p["pelvis"], p["chest"]))
bones = [("Hips", None, p["pelvis"], mid), ("Spine", "Hips", mid, p["chest"]),
         ("Neck", "Spine", p["chest"], p["neck"]), ("Head", "Neck", p["neck"], p["head_top"])]
for side, s in (("Left", "l"), ("Right", "r")):
    bones += [(side + "Shoulder", "Spine", p["chest"], p["shoulder_" + s]),
              (side + "Arm", side + "Shoulder", p["shoulder_" + s], p["elbow_" + s]),
              (side + "ForeArm", side + "Arm", p["elbow_" + s], p["wrist_" + s]),
              (side + "UpLeg", "Hips", p["hip_" + s], p["knee_" + s]),
              (side + "Leg", side + "UpLeg", p["knee_" + s], p["ankle_" + s])]
bpy.ops.wm.read_factory_settings(use_empty=True)
obj = bpy.data.objects.new("Rig", bpy.data.armatures.new("Rig"))
bpy.context.scene.collection.objects.link(obj)
bpy.context.view_layer.objects.active = obj
bpy.ops.object.mode_set(mode="EDIT")
for name, parent, head, tail in bones:
    bone = obj.data.edit_bones.new("mixamorig:" + name)
    bone.head, bone.tail = head, tail
    if parent:
        bone.parent = obj.data.edit_bones["mixamorig:" + parent]
bpy.ops.object.mode_set(mode="OBJECT")
bpy.ops.wm.save_as_mainfile(filepath={out!r})
"""
READ_RETARGET = """
import bpy, json
""" + ACTION_CURVES + """
rig = bpy.data.objects["Rig"]
action = rig.animation_data.action
curves = action_curves(action)
print("READBACK" + json.dumps({
    "action": action.name,
    "actions": sorted(a.name for a in bpy.data.actions),
    "key_frames": sorted({int(k.co[0]) for c in curves for k in c.keyframe_points}),
}))
"""


def blender(*args, timeout=600):
    done = subprocess.run([str(TOOL), "blender", *args], cwd=REPO, capture_output=True, text=True,
                          timeout=timeout)
    return done.returncode, done.stdout + done.stderr


def read_back(blend, script=READ_BACK):
    code, out = blender("-b", str(blend), "--python-expr", script)
    line = next((ln for ln in out.splitlines() if ln.startswith("READBACK")), None)
    assert line is not None, out
    return json.loads(line[len("READBACK"):])


@pytest.fixture(scope="module")
def case(tmp_path_factory):
    # under /tmp: the chroot sees /tmp at the same path
    folder = tmp_path_factory.mktemp("binary")
    synthetic.render_case(str(folder / "walk"), motion="walk", n_frames=N_FRAMES,
                          image_size=(256, 144))
    focal = json.loads((folder / "walk" / "gt.json").read_text())["camera"]["focal_px"]
    return folder, focal


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    dist = tmp_path_factory.mktemp("dist")
    build = subprocess.run(
        [sys.executable, str(REPO / "scripts" / "build_extension.py"), "--blender",
         f"{TOOL} blender", "--platforms", "linux-x64", "--out-dir", str(dist)],
        cwd=REPO, capture_output=True, text=True, timeout=900)
    assert build.returncode == 0, build.stdout + build.stderr
    zips = sorted(dist.glob("vidmocap-*-linux_x64.zip"))
    assert len(zips) == 1, build.stdout
    # a run stopped before its teardown leaves the extension installed: start from none
    blender("--command", "extension", "remove", "user_default.vidmocap")
    code, out = blender("--command", "extension", "install-file", "-r", "user_default",
                        "--enable", str(zips[0]))
    assert code == 0 and "Installed" in out, out
    yield zips[0]
    blender("--command", "extension", "remove", "user_default.vidmocap")


def test_batch_script_from_the_checkout(case, tmp_path):
    folder, focal = case
    out = tmp_path / "walk.blend"
    code, text = blender("-b", "--python", str(REPO / "scripts" / "vidmocap_batch.py"), "--",
                         "run", str(folder / "walk" / "clip.mp4"), "--markers",
                         str(folder / "walk" / "markers.json"), "--out", str(out),
                         "--focal-px", str(focal))
    assert code == 0, text
    assert read_back(out)["key_frames"] == list(range(1, N_FRAMES + 1))


def test_installed_extension_converts_a_clip_headless(installed, case, tmp_path):
    folder, focal = case
    out = tmp_path / "walk.blend"
    code, text = blender("-b", "-c", "vidmocap", "run", str(folder / "walk" / "clip.mp4"),
                         "--markers", str(folder / "walk" / "markers.json"), "--out", str(out),
                         "--bvh", str(tmp_path / "walk.bvh"),
                         "--sheet", str(tmp_path / "sheet.png"), "--focal-px", str(focal))
    assert code == 0, text
    assert "1 converted, 0 failed" in text
    # none of Blender's chatter about our temporary files or its offscreen GPU context
    assert not [line for line in text.splitlines()
                if any(w in line for w in ("EGL", "Saved", ".tmp-", "vidmocap-preview-"))], text
    assert out.exists() and (tmp_path / "walk.bvh").exists() and (tmp_path / "sheet.png").exists()
    result = read_back(out)
    assert result["version"][:2] == [4, 3]
    assert result["armatures"] == ["VidMocap_walk"] and result["actions"] == ["walk"]
    assert len(result["bones"]) == 15 and result["curves"] == 3 + 4 * 15
    assert result["key_frames"] == list(range(1, N_FRAMES + 1))
    assert result["camera"] == "VidMocap_walk_camera"
    assert result["frame_range"] == [1, N_FRAMES]


def test_installed_command_exits_nonzero_when_a_clip_fails(installed, case, tmp_path):
    folder, focal = case
    clips = tmp_path / "clips"
    shutil.copytree(folder / "walk", clips / "walk")
    (clips / "broken").mkdir()
    shutil.copy(folder / "walk" / "markers.json", clips / "broken" / "markers.json")
    (clips / "broken" / "clip.mp4").write_bytes(b"not a movie")
    code, text = blender("-b", "-c", "vidmocap", "run", str(clips), "--out-dir",
                         str(tmp_path / "out"), "--focal-px", str(focal))
    assert code == 1, text
    assert "1 converted, 1 failed" in text
    assert f"{clips / 'broken' / 'clip.mp4'}: Blender cannot read its frames" in text
    assert sorted(os.listdir(tmp_path / "out")) == ["walk.blend"]


def test_installed_command_one_undecodable_clip_exits_2_with_one_line(installed, case, tmp_path):
    folder, _focal = case
    bad = tmp_path / "bad.mp4"
    bad.write_bytes(b"not a movie")
    code, text = blender("-b", "-c", "vidmocap", "run", str(bad), "--markers",
                         str(folder / "walk" / "markers.json"), "--out", str(tmp_path / "x.blend"))
    assert code == 2, text
    ours = [line for line in text.splitlines() if line.startswith("vidmocap")]
    assert ours == [f"vidmocap: {bad}: Blender cannot read its frames (not a movie or image "
                    "sequence it can decode)"], text
    assert "image_size" not in text and sorted(os.listdir(tmp_path)) == ["bad.mp4"]


def test_installed_command_retargets_and_exports_fbx(installed, case, tmp_path):
    """--retarget FILE.blend:ARMATURE --in-place --fbx in Blender 4.3 (legacy animation API)."""
    folder, focal = case
    rig = tmp_path / "rig.blend"
    code, text = blender("-b", "--python-expr", MAKE_RIG.format(repo=str(REPO), out=str(rig)))
    assert code == 0 and rig.exists(), text
    out, fbx = tmp_path / "walk.blend", tmp_path / "walk.fbx"
    code, text = blender("-b", "-c", "vidmocap", "run", str(folder / "walk" / "clip.mp4"),
                         "--markers", str(folder / "walk" / "markers.json"), "--out", str(out),
                         "--retarget", f"{rig}:Rig", "--in-place", "--fbx", str(fbx),
                         "--focal-px", str(focal))
    assert code == 0, text
    assert "retargeted onto Rig" in text and fbx.stat().st_size > 0
    result = read_back(out, READ_RETARGET)
    assert result["action"] == "VidMocap_walk_on_Rig"
    assert result["actions"] == ["VidMocap_walk_on_Rig", "walk"]
    assert result["key_frames"] == list(range(1, N_FRAMES + 1))
    code, text = blender("-b", "-c", "vidmocap", "run", str(folder / "walk" / "clip.mp4"),
                         "--markers", str(folder / "walk" / "markers.json"), "--out",
                         str(tmp_path / "bad.blend"), "--retarget", f"{rig}:Nope")
    assert code == 2 and "no object 'Nope'" in text, text
    assert not (tmp_path / "bad.blend").exists()


OVERLAY_H264 = """
import json, sys
sys.path.insert(0, {repo!r})
import cv2
from core.io.overlay import fourcc_text, write_overlay_video
from core.sample import render_case
case = render_case({folder!r}, n_frames=10, image_size=(320, 180), seed=11)
notes = []
fourcc = write_overlay_video(case.clip_path, case.truth_tracks(), {out!r}, note=notes.append)
capture = cv2.VideoCapture({out!r})
print("OVERLAY" + json.dumps({{"fourcc": fourcc, "notes": notes,
                              "codec": fourcc_text(capture.get(cv2.CAP_PROP_FOURCC)),
                              "frames": int(capture.get(cv2.CAP_PROP_FRAME_COUNT))}}))
"""


def test_overlay_movie_is_h264_with_debians_opencv(tmp_path):
    """Debian's OpenCV links an FFmpeg with an H.264 encoder (the pip wheels' has none): there
    overlay.mp4 is H.264, with no fallback note."""
    script = OVERLAY_H264.format(repo=str(REPO), folder=str(tmp_path / "case"),
                                 out=str(tmp_path / "overlay.mp4"))
    done = subprocess.run([str(TOOL), "python", "-c", script], cwd=REPO, capture_output=True,
                          text=True, timeout=600)
    line = next((ln for ln in done.stdout.splitlines() if ln.startswith("OVERLAY")), None)
    assert line is not None, done.stdout + done.stderr
    result = json.loads(line[len("OVERLAY"):])
    assert result == {"fourcc": "avc1", "notes": [], "codec": "h264", "frames": 10}, result


# Xvfb and the GUI Blender started inside the chroot; Blender quits itself when the script is done
GUI_RUNNER = """
import os, random, subprocess, sys, time
display = ":%d" % random.randint(300, 399)
xvfb = subprocess.Popen(["Xvfb", display, "-screen", "0", "1280x720x24"],
                        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
time.sleep(2)
try:
    done = subprocess.run(["blender", "--factory-startup", "--enable-event-simulate", "--python",
                           sys.argv[1], "--"] + sys.argv[2:], env=dict(os.environ, DISPLAY=display),
                          capture_output=True, text=True, timeout=500)
    print(done.stdout[-3000:], done.stderr[-3000:])
finally:
    xvfb.kill()
"""


def test_modal_build_skeleton_in_the_gui_stops_on_esc_and_finishes(case, tmp_path):
    """The real button in Blender 4.3's GUI: Build Skeleton runs modal (the solve in a worker,
    the status line showing its progress), Esc leaves the file exactly as it was (no armature,
    action, body or camera; the clip camera's focal length and estimate unchanged), and a second
    press keys the armature on every frame."""
    folder, _focal = case
    out = tmp_path / "gui.json"
    done = subprocess.run([str(TOOL), "python", "-c", GUI_RUNNER,
                           str(REPO / "tests" / "blender_gui_build_skeleton.py"), str(REPO),
                           str(folder / "walk"), str(out)],
                          cwd=REPO, capture_output=True, text=True, timeout=600)
    assert out.exists(), done.stdout + done.stderr
    result = json.loads(out.read_text())
    assert "error" not in result, result["error"]
    assert result["track"] == ["FINISHED"]
    assert result["invoke_1"] == result["invoke_2"] == ["RUNNING_MODAL"]
    assert any(status.startswith("Building skeleton:") for _t, status in result["events"])
    assert result["poll_while_running"] is False and result["poll_after"] is True  # one at a time
    assert result["stop_status"] == "Build Skeleton stopped: the scene is as it was"
    assert result["after_stop"] == result["before"]
    assert "VidMocap_walk" not in result["before"]["blocks"]["objects"]
    assert result["finish_status"].startswith(f"Keyed {N_FRAMES} frames")
    assert result["keyed_frames"] == list(range(1, N_FRAMES + 1))
    blocks = result["after_finish"]["blocks"]
    assert "VidMocap_walk" in blocks["objects"] and blocks["actions"] == ["walk"]


def test_the_zip_holds_what_the_addon_runs_and_no_test_fixtures(installed):
    names = set(zipfile.ZipFile(installed).namelist())
    assert {"blender_manifest.toml", "vidmocap_addon/__init__.py", "core/tracks/tracker.py",
            "core/skeleton/reconstruct.py", "core/retarget/maths.py", "core/io/video.py",
            "models/pose_landmark_full.tflite"} <= names
    assert not [n for n in names if n.startswith(("core/sample/", "tests/", "benchmarks/",
                                                  "scripts/", "docs/"))]
