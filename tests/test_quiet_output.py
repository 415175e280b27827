"""What the user sees from the demo and the headless batch: our lines and the progress bars,
none of Blender's chatter (temporary file names, the first offscreen render's EGL errors, the
FBX exporter's progress). Both run in a fresh process, as a user runs them, with the bpy module."""

import json
import os
import subprocess
import sys

import pytest

import bpy
import core.sample as synthetic

from vidmocap_addon.quiet import held_output  # noqa: E402

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CHATTER = ("EGL", "Saved", ".tmp-", "vidmocap-preview-", "FBX export", "export finished", "Info:")


def _chatter(text):
    return [line for line in text.replace("\r", "\n").splitlines()
            if any(word in line for word in CHATTER)]


def test_held_output_drops_c_level_output_and_re_emits_it_on_failure(capfd):
    with held_output():
        os.write(1, b"Saved: '/tmp/x.png'\n")
        os.write(2, b"EGL Error (0x3009)\n")
    print("after", flush=True)
    captured = capfd.readouterr()
    assert captured.out == "after\n" and captured.err == ""
    with pytest.raises(ZeroDivisionError):
        with held_output():
            os.write(1, b"why it failed\n")
            1 / 0
    captured = capfd.readouterr()
    assert captured.out == "" and captured.err == "why it failed\n"


def test_batch_output_holds_no_blender_chatter(tmp_path):
    case = tmp_path / "walk"
    synthetic.render_case(str(case), motion="walk", n_frames=8, image_size=(256, 144))
    focal = json.loads((case / "gt.json").read_text())["camera"]["focal_px"]
    out = tmp_path / "out"
    done = subprocess.run(
        [sys.executable, os.path.join(REPO, "scripts", "vidmocap_batch.py"), "--", "run",
         str(case / "clip.mp4"), "--markers", str(case / "markers.json"),
         "--out", str(out / "walk.blend"), "--bvh", str(out / "walk.bvh"),
         "--fbx", str(out / "walk.fbx"), "--sheet", str(out / "sheet.png"),
         "--focal-px", str(focal)], cwd=REPO, capture_output=True, text=True, timeout=600)
    text = done.stdout + done.stderr
    assert done.returncode == 0, text
    assert sorted(os.listdir(out)) == ["sheet.png", "walk.blend", "walk.bvh", "walk.fbx"]
    assert _chatter(text) == [], text
    assert "1 converted, 0 failed" in done.stdout


def test_demo_output_holds_no_blender_chatter(tmp_path):
    done = subprocess.run([sys.executable, os.path.join(REPO, "scripts", "demo.py"),
                           str(tmp_path / "demo"), "--frames", "12"],
                          cwd=REPO, capture_output=True, text=True, timeout=600)
    text = done.stdout + done.stderr
    assert done.returncode == 0, text
    assert (tmp_path / "demo" / "preview.png").is_file()
    assert _chatter(text) == [], text
