"""``python -m core batch ... --blend --blender BINARY``: the Blender outputs through a real Blender
binary (Debian's 4.3 in ../shared/tools/blender-chroot), and Blender's own failure reported as
the clip's one line."""

import os
import shutil

import pytest

from benchmarks.batch_throughput import make_clips
from core.cli.main import main
from blender_chroot import MARKS, TOOL

pytestmark = MARKS
SIZE = (256, 144)
FOCAL_PX = 35.0 / 36.0 * SIZE[0]


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    # under /tmp: the chroot sees /tmp at the same path
    root = tmp_path_factory.mktemp("batch_binary")
    make_clips(str(root / "clips"), 1, n_frames=8, image_size=SIZE)
    wrapper = root / "blender"
    wrapper.write_text(f'#!/bin/sh\nexec "{TOOL}" blender "$@"\n')
    wrapper.chmod(0o755)
    return root, str(wrapper)


def test_blend_and_bvh_through_the_binary(setup, capsys):
    root, blender = setup
    out = root / "out"
    code = main(["batch", str(root / "clips"), "--out-dir", str(out), "--blend", "--bvh",
                 "--focal-px", repr(FOCAL_PX), "--blender", blender])
    assert code == 0, capsys.readouterr()
    assert sorted(os.listdir(out)) == ["batch.json", "clip_00.blend", "clip_00.bvh",
                                       "clip_00.manifest.json", "clip_00.skeleton.json",
                                       "clip_00.tracks.json"]
    assert (out / "clip_00.bvh").read_text().startswith("HIERARCHY")


def test_blender_failure_is_the_clips_one_line(setup, tmp_path, capsys):
    root, blender = setup
    rig = tmp_path / "rig.blend"
    rig.write_bytes(b"not a blend file")
    out = tmp_path / "out"
    code = main(["batch", str(root / "clips"), "--out-dir", str(out), "--retarget",
                 f"{rig}:Armature", "--focal-px", repr(FOCAL_PX), "--blender", blender])
    text = capsys.readouterr().out
    assert code == 1
    assert f"Blender: {rig}: cannot read" in text
    assert sorted(os.listdir(out)) == ["batch.json"]
    shutil.rmtree(out)
