"""The preview sheet with the bpy module (Blender 5.0.1): the keyed armature from a second camera.

One generated walk (10 frames, 320 x 180) is built into the real armature of vidmocap_addon.armature
from its ground truth (no tracking, no solving: the skeleton is known), then rendered with
Workbench at 160 x 90 on 3 frames per sheet.
"""

import cv2
import numpy as np
import pytest

import bpy

from bpy_extras.object_utils import world_to_camera_view  # noqa: E402

from core.io.formats import Skeleton3D  # noqa: E402
from core.io.preview_sheet import BACKGROUND_BGR, read_image, tile_origin  # noqa: E402
from core.sample import render_case  # noqa: E402
from core.io.video import open_video  # noqa: E402
from vidmocap_addon import armature, pipeline  # noqa: E402
from vidmocap_addon.preview_render import (BODY_RGBA, TEMPORARY_BODY, TEMPORARY_FLOOR,  # noqa: E402
                                           render_preview)

N_FRAMES = 10
CLIP_SIZE = (320, 180)
TILE = (160, 90)


@pytest.fixture(scope="module")
def case(tmp_path_factory):
    return render_case(tmp_path_factory.mktemp("walk"), motion="walk", n_frames=N_FRAMES,
                       image_size=CLIP_SIZE, seed=3)


@pytest.fixture
def built(case):
    """A fresh file with the clip and its armature (body and solved camera) keyed on every frame."""
    pipeline.reset_file()
    clip = pipeline.load_clip(case.clip_path, "walk")
    r, t = case.camera["R_world_to_cam"], case.camera["t_world_to_cam"]
    # x_world = R^T (x_cam - t): the camera-to-world transform of the known camera
    world = {"R_cam_to_world": r.T.tolist(), "t_cam_to_world": (-r.T @ t).tolist()}
    skeleton = Skeleton3D(frames=case.frames.copy(), xyz=case.xyz_cam.copy(),
                          focal_px=case.camera["focal_px"],
                          principal_point=np.asarray(case.camera["principal_point"]),
                          extra={"world": world})
    obj = armature.build(bpy.context, clip, skeleton, height_m=1.75)
    return bpy.context.scene, obj


def _body_pixels(tile_bgr):
    """(H, W) bool: orange pixels (the body's colour, shaded): red well above blue."""
    tile = tile_bgr.astype(np.int16)
    return (tile[..., 2] - tile[..., 0] > 60) & (tile[..., 2] > 90)


def _tile(sheet, index, side):
    x, y = tile_origin(index, side, TILE)
    return sheet[y:y + TILE[1], x:x + TILE[0]]


def _check_renders(scene, obj, sheet, result):
    camera = bpy.data.objects[result["camera"]]
    for index, frame in enumerate(result["scene_frames"]):
        render = _tile(sheet, index, 1)
        body = _body_pixels(render)
        assert body.mean() > 0.01, f"frame {frame}: the body covers {body.mean():.4f} of the tile"
        # every joint of that frame, projected through the preview camera, is inside the tile,
        # and the middle of the trunk (the spine bone) is drawn in the body's colour
        scene.frame_set(frame)
        evaluated = obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
        spine = evaluated.pose.bones["spine"]
        ends = [evaluated.matrix_world @ p for b in evaluated.pose.bones for p in (b.head, b.tail)]
        for point in ends + [evaluated.matrix_world @ ((spine.head + spine.tail) / 2)]:
            u, v, depth = world_to_camera_view(scene, camera, point)
            assert depth > 0 and 0.0 < u < 1.0 and 0.0 < v < 1.0
        x, y = int(u * TILE[0]), int((1.0 - v) * TILE[1])
        assert body[y - 1:y + 2, x - 1:x + 2].any(), f"frame {frame}: no body at the trunk"
        # the sky is transparent: the sheet's background shows through at the top right corner
        assert tuple(render[1, -2]) == BACKGROUND_BGR


def test_preview_sheet_of_the_keyed_armature(built, case, tmp_path):
    scene, obj = built
    solved_camera = scene.camera
    body = bpy.data.objects["VidMocap_walk_body"]
    before = (scene.render.engine, scene.render.resolution_x, scene.render.resolution_y,
              scene.render.film_transparent, scene.view_settings.view_transform,
              scene.display.shading.color_type, tuple(body.color))
    scene.frame_set(4)
    out = tmp_path / "preview.png"
    result = render_preview(scene, obj, case.clip_path, str(out), frames=3, resolution=TILE)
    # everything is as it was, but for the preview camera
    assert scene.camera == solved_camera and scene.frame_current == 4
    assert before == (scene.render.engine, scene.render.resolution_x, scene.render.resolution_y,
                      scene.render.film_transparent, scene.view_settings.view_transform,
                      scene.display.shading.color_type, tuple(body.color))
    assert tuple(body.color) != BODY_RGBA
    assert TEMPORARY_FLOOR not in bpy.data.objects and TEMPORARY_FLOOR not in bpy.data.meshes
    assert result["frames"] == result["scene_frames"] == [1, 5, 10]  # spread, ends included
    assert result["temporary_body"] is False  # armature.py's body mesh is what renders
    sheet = read_image(out)
    # 2 pairs per row, 3 pairs -> 2 rows; tiles 160 x 90, 4 px gaps, 12 px between pairs
    assert sheet.shape == (2 * (90 + 4) + 4, 4 + 2 * (2 * 160 + 4) + 12 + 4, 3)
    assert result["sheet_size"] == (sheet.shape[1], sheet.shape[0])
    _check_renders(scene, obj, sheet, result)
    # the left tiles are the clip's frames (below the label)
    video = open_video(case.clip_path)
    for index, frame in enumerate(result["frames"]):
        original = cv2.resize(video.read(frame), TILE, interpolation=cv2.INTER_AREA)
        left = _tile(sheet, index, 0)
        assert np.abs(left[30:].astype(int) - original[30:]).mean() < 1.0
    # again, from the other side: the same camera is moved, not a second one added
    again = render_preview(scene, obj, case.clip_path, str(tmp_path / "again.png"),
                           frames=[2, 5], angle_deg=-90.0, resolution=TILE)
    assert again["camera"] == result["camera"] == "VidMocap_walk_preview_camera"
    cameras = [o.name for o in bpy.data.objects if o.type == 'CAMERA']
    assert sorted(cameras) == ["VidMocap_walk_camera", "VidMocap_walk_preview_camera"]
    _check_renders(scene, obj, read_image(tmp_path / "again.png"), again)


def test_an_armature_without_a_body_or_a_camera_gets_a_temporary_body(built, case, tmp_path):
    scene, obj = built
    bpy.data.objects.remove(bpy.data.objects["VidMocap_walk_body"])
    bpy.data.objects.remove(bpy.data.objects["VidMocap_walk_camera"])
    assert scene.camera is None
    result = render_preview(scene, obj, case.clip_path, str(tmp_path / "bare.png"), frames=2,
                            resolution=TILE)
    assert result["temporary_body"] is True and scene.camera is None
    _check_renders(scene, obj, read_image(tmp_path / "bare.png"), result)
    assert TEMPORARY_BODY not in bpy.data.objects and TEMPORARY_BODY not in bpy.data.meshes
    assert [o.type for o in scene.objects if o.type == 'MESH'] == []


def test_frames_outside_the_clip_are_an_error(built, case, tmp_path):
    from core.errors import VidmocapError

    scene, obj = built
    out = tmp_path / "none.png"
    with pytest.raises(VidmocapError, match="none of the scene frames 20-30 is one of the clip's "
                                            "frames 1-10"):
        render_preview(scene, obj, case.clip_path, str(out), frames=[20, 30], resolution=TILE)
    assert not out.exists()
