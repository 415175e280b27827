"""Registration, the animation shim and the headless command with the bpy module (Blender 5.0.1)."""

import json
import os
import shutil

import numpy as np
import pytest

import bpy

import vidmocap_addon  # noqa: E402
from vidmocap_addon import anim_compat, cli, pipeline, pose_math  # noqa: E402


def test_register_and_unregister_twice():
    for _round in range(2):
        vidmocap_addon.register()
        assert hasattr(bpy.types.MovieClip, "vidmocap")
        assert hasattr(bpy.types, "VIDMOCAP_PT_main")
        for name in ("add_joint_markers", "track_joints", "build_skeleton"):
            assert hasattr(bpy.ops.vidmocap, name)
        vidmocap_addon.unregister()
        assert not hasattr(bpy.types.MovieClip, "vidmocap")
        assert not hasattr(bpy.types, "VIDMOCAP_PT_main")


def test_anim_shim_keys_in_bulk_and_never_stacks():
    pipeline.reset_file()
    obj = bpy.data.objects.new("keyed", None)
    bpy.context.scene.collection.objects.link(obj)
    frames = np.arange(1, 11)
    for offset in (0.0, 5.0):  # keying twice replaces the first keys
        action = anim_compat.assign_action(obj, "keyed_action")
        values = np.column_stack([frames * 0.1 + offset, -frames * 0.2, np.zeros(10)])
        anim_compat.key_array(obj, action, "location", frames, values, "Object Transforms")
    assert [a.name for a in bpy.data.actions] == ["keyed_action"]
    curves = anim_compat.fcurves(action)
    assert sorted(c.array_index for c in curves) == [0, 1, 2]
    assert all(len(c.keyframe_points) == 10 for c in curves)
    bpy.context.scene.frame_set(4)
    np.testing.assert_allclose(tuple(obj.location), (5.4, -0.8, 0.0), atol=1e-5)
    if anim_compat.SLOTTED:
        assert obj.animation_data.action_slot is not None and len(action.slots) == 1


def test_pose_rotations_reproduce_a_rotated_rest_pose(rng):
    """Joints of the rest pose turned by a known rotation give that rotation on the root bone and
    identity on every other bone (nothing bends)."""
    from core.body import BONES, JOINT_INDEX, REST_POSE_UNIT
    from scipy.spatial.transform import Rotation
    from vidmocap_addon.armature import parent_bones
    rest = np.array([REST_POSE_UNIT[j] for j in JOINT_INDEX]) * 1.8
    turn = Rotation.from_rotvec(rng.normal(size=(4, 3)) * 0.7)
    world = np.einsum("fij,nj->fni", turn.as_matrix(), rest)
    z_forward = np.array([0.0, -1.0, 0.0])
    rest_matrices = {}
    for name, head, tail in BONES:
        y = pose_math.unit(rest[JOINT_INDEX[tail]] - rest[JOINT_INDEX[head]])
        x = np.cross(y, z_forward)
        rest_matrices[name] = np.column_stack([x, y, np.cross(x, y)])
    q = pose_math.pose_rotations(world, JOINT_INDEX, BONES, parent_bones(), rest_matrices)
    for name, _head, _tail in BONES:
        if name == "spine":
            m = rest_matrices["spine"]
            expected = pose_math.quaternions_from_matrices(m.T @ turn.as_matrix() @ m)
            np.testing.assert_allclose(np.abs(np.sum(q[name] * expected, axis=-1)), 1.0, atol=1e-9)
        else:
            np.testing.assert_allclose(np.abs(q[name][:, 0]), 1.0, atol=1e-9, err_msg=name)


@pytest.fixture(scope="module")
def addon():
    vidmocap_addon.register()
    yield
    vidmocap_addon.unregister()


@pytest.fixture(scope="module")
def generated(tmp_path_factory, addon):
    import core.sample as synthetic
    folder = tmp_path_factory.mktemp("clips")
    synthetic.render_case(str(folder / "walk"), motion="walk", n_frames=8, image_size=(256, 144))
    focal = json.loads((folder / "walk" / "gt.json").read_text())["camera"]["focal_px"]
    return folder, focal


def test_cli_converts_one_clip(generated, tmp_path, capsys):
    folder, focal = generated
    import cv2
    out, sheet = tmp_path / "walk.blend", tmp_path / "sheet.png"
    code = cli.main(["run", str(folder / "walk" / "clip.mp4"), "--markers",
                     str(folder / "walk" / "markers.json"), "--out", str(out),
                     "--sheet", str(sheet), "--focal-px", str(focal)])
    text = capsys.readouterr().out
    assert code == 0, text
    assert "1 converted, 0 failed" in text and out.stat().st_size > 0
    assert "VidMocap_walk" in bpy.data.objects and not list(tmp_path.glob(".tmp-*"))
    assert cv2.imread(str(sheet)) is not None  # clip frames beside renders (preview_render)
    assert "VidMocap_walk_preview_camera" in bpy.data.objects
    assert bpy.context.scene.camera.name == "VidMocap_walk_camera"


def test_cli_folder_form_goes_on_after_a_bad_clip(generated, tmp_path, capsys):
    folder, focal = generated
    clips = tmp_path / "clips"
    shutil.copytree(folder / "walk", clips / "good")
    shutil.copytree(folder / "walk", clips / "bad")
    markers = json.loads((clips / "bad" / "markers.json").read_text())
    del markers["joints"]["knee_l"]
    (clips / "bad" / "markers.json").write_text(json.dumps(markers))
    code = cli.main(["run", str(clips), "--out-dir", str(tmp_path / "out"),
                     "--focal-px", str(focal)])
    text = capsys.readouterr().out
    assert code == 1, text
    assert "1 converted, 1 failed" in text and "'knee_l' is missing" in text
    assert sorted(os.listdir(tmp_path / "out")) == ["good.blend"]


@pytest.mark.parametrize("argv, message", [
    (["run", "nowhere.mp4", "--markers", "m.json"], "needs --out"),
    (["run", "nowhere.mp4"], "give --markers"),
    (["walk"], "invalid choice"),
])
def test_cli_bad_command_lines_exit_2(argv, message, capsys):
    assert cli.main(argv) == 2
    assert message in capsys.readouterr().out


def test_cli_missing_clip_fails_with_one_line(addon, tmp_path, capsys):
    markers = tmp_path / "m.json"
    markers.write_text(json.dumps({"image_size": [64, 64], "frame": 1,
                                   "joints": {j: [10, 10] for j in vidmocap_addon.core_access
                                              .skeleton_model().JOINTS}}))
    code = cli.main(["run", str(tmp_path / "nowhere.mp4"), "--markers", str(markers),
                     "--out", str(tmp_path / "x.blend")])
    text = capsys.readouterr().out
    assert code == 2 and "no such clip" in text and not (tmp_path / "x.blend").exists()
    assert len(text.strip().splitlines()) == 1, text


@pytest.mark.parametrize("content", [b"", bytes(range(256)) * 40], ids=["empty", "garbage"])
def test_cli_clip_blender_cannot_decode_is_one_line_naming_it(generated, tmp_path, capfd,
                                                               content):
    """Blender loads an undecodable .mp4 as a 256 x 256 clip of no frames: the command says the
    clip is unreadable (not that the markers' image size is wrong), exit 2, nothing written, and
    none of Blender's own loader errors reach the terminal."""
    folder, _focal = generated
    bad = tmp_path / "bad.mp4"
    bad.write_bytes(content)
    out = tmp_path / "out"
    code = cli.main(["run", str(bad), "--markers", str(folder / "walk" / "markers.json"),
                     "--out", str(out / "x.blend")])
    captured = capfd.readouterr()
    assert code == 2, captured.out
    assert captured.out.strip().splitlines() == [
        f"vidmocap: {bad}: Blender cannot read its frames (not a movie or image sequence it can "
        "decode)"]
    assert captured.err == "" and not out.exists()
    assert not bpy.data.movieclips  # the check leaves the file empty


def test_cli_folder_form_names_an_undecodable_clip_and_goes_on(generated, tmp_path, capsys):
    folder, focal = generated
    clips = tmp_path / "clips"
    shutil.copytree(folder / "walk", clips / "good")
    shutil.copytree(folder / "walk", clips / "bad")
    (clips / "bad" / "clip.mp4").write_bytes(bytes(range(256)) * 40)
    code = cli.main(["run", str(clips), "--out-dir", str(tmp_path / "out"),
                     "--focal-px", str(focal)])
    text = capsys.readouterr().out
    assert code == 1, text
    assert "1 converted, 1 failed" in text
    assert f"{clips / 'bad' / 'clip.mp4'}: Blender cannot read its frames" in text
    assert "image_size" not in text


@pytest.fixture(scope="module")
def walk_320(tmp_path_factory, addon):
    """A 12-frame generated walk at 320 x 180, and a .blend holding a Mixamo-named rig
    ("Mixamo": A-pose, random rolls, centimetres under a turned object, a mesh parented to it)
    and a lamp."""
    import core.sample as synthetic
    from test_addon_retarget import save_character_blend
    folder = tmp_path_factory.mktemp("walk320")
    synthetic.render_case(str(folder / "walk"), motion="walk", n_frames=12, image_size=(320, 180))
    focal = json.loads((folder / "walk" / "gt.json").read_text())["camera"]["focal_px"]
    pipeline.reset_file()
    scene = bpy.context.scene
    blend = save_character_blend(scene, folder / "character.blend")
    pipeline.reset_file()
    return folder / "walk", focal, blend


def test_cli_retargets_onto_a_rig_and_exports_fbx(walk_320, tmp_path, capsys):
    """--retarget FILE.blend:ARMATURE --fbx --bvh: the .blend holds the rig (and its mesh) with
    one baked Action keyed on every frame, beside the VidMocap armature; the FBX re-imports as
    that rig, animated; the BVH is the rig's."""
    case, focal, rig_blend = walk_320
    out, fbx, bvh = tmp_path / "walk.blend", tmp_path / "walk.fbx", tmp_path / "walk.bvh"
    code = cli.main(["run", str(case / "clip.mp4"), "--markers", str(case / "markers.json"),
                     "--out", str(out), "--retarget", f"{rig_blend}:Mixamo", "--fbx", str(fbx),
                     "--bvh", str(bvh), "--focal-px", str(focal)])
    text = capsys.readouterr().out
    assert code == 0, text
    assert "retargeted onto Mixamo" in text and "1 converted, 0 failed" in text
    assert not list(tmp_path.glob(".tmp-*"))
    bpy.ops.wm.open_mainfile(filepath=str(out))
    names = {o.name for o in bpy.data.objects}
    assert {"VidMocap_walk", "Mixamo", "Body"} <= names and "Lamp" not in names
    target = bpy.data.objects["Mixamo"]
    action = target.animation_data.action
    assert action.name == "VidMocap_walk_on_Mixamo"
    assert sorted(a.name for a in bpy.data.actions) == ["VidMocap_walk_on_Mixamo", "walk"]
    curves = anim_compat.fcurves(action)
    assert any('"mixamorig:Hips"].location' in c.data_path for c in curves)
    for curve in curves:
        assert [int(k.co[0]) for k in curve.keyframe_points] == list(range(1, 13)), curve.data_path
    with open(bvh, encoding="utf-8") as f:
        assert "mixamorig:LeftUpLeg" in f.read()
    rig_bones = {b.name for b in target.data.bones}
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_scene.fbx(filepath=str(fbx), anim_offset=0.0)
    (imported,) = [o for o in bpy.data.objects if o.type == 'ARMATURE']
    assert {b.name for b in imported.data.bones} == rig_bones
    assert imported.animation_data is not None and imported.animation_data.action is not None
    first, last = imported.animation_data.action.frame_range
    assert (round(first), round(last)) == (1, 12)


def test_cli_fbx_of_the_skeleton_and_folder_form(walk_320, tmp_path, capsys):
    """Without --retarget, --fbx writes the VidMocap skeleton (and its body); the folder form's
    bare --fbx writes D/NAME.fbx; --no-foot-contact is accepted."""
    case, focal, _rig = walk_320
    clips = tmp_path / "clips"
    shutil.copytree(case, clips / "walk")
    code = cli.main(["run", str(clips), "--out-dir", str(tmp_path / "out"), "--fbx",
                     "--no-foot-contact", "--focal-px", str(focal)])
    text = capsys.readouterr().out
    assert code == 0, text
    assert "planted" not in text  # foot contact off
    assert sorted(os.listdir(tmp_path / "out")) == ["walk.blend", "walk.fbx"]
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_scene.fbx(filepath=str(tmp_path / "out" / "walk.fbx"), anim_offset=0.0)
    (imported,) = [o for o in bpy.data.objects if o.type == 'ARMATURE']
    from core.body import BONES
    assert {b.name for b in imported.data.bones} == {name for name, _h, _t in BONES}


@pytest.mark.parametrize("extra, message", [
    (["--retarget", "{rig}"], "give FILE.blend:ARMATURE"),
    (["--retarget", "{rig}:"], "give FILE.blend:ARMATURE"),
    (["--retarget", "{missing}:Mixamo"], "no such .blend file"),
    (["--retarget", "{rig}:Nope"], "no object 'Nope'"),
    (["--retarget", "{rig}:Lamp"], "not an armature"),
    (["--in-place"], "--in-place needs --retarget"),
    (["--fbx"], "--fbx needs a file name"),
    (["--fbx", "{tmp}/walk.obj"], "must end in .fbx"),
])
def test_cli_bad_retarget_and_export_values_exit_2_writing_nothing(walk_320, tmp_path, capsys,
                                                                   extra, message):
    case, focal, rig_blend = walk_320
    values = {"rig": rig_blend, "missing": tmp_path / "missing.blend", "tmp": tmp_path}
    out = tmp_path / "walk.blend"
    code = cli.main(["run", str(case / "clip.mp4"), "--markers", str(case / "markers.json"),
                     "--out", str(out), "--focal-px", str(focal)]
                    + [arg.format(**values) for arg in extra])
    text = capsys.readouterr().out
    assert code == 2, text
    assert message in text and len(text.strip().splitlines()) == 1, text
    assert os.listdir(tmp_path) == []


def test_cli_folder_form_side_outputs_take_no_file_name(tmp_path, capsys):
    code = cli.main(["run", str(tmp_path), "--out-dir", str(tmp_path / "out"), "--fbx", "x.fbx"])
    assert code == 2 and "--fbx takes no file name in the folder form" in capsys.readouterr().out
    assert os.listdir(tmp_path) == []
