"""The preview sheet in a real Blender binary: 4.3 in the chroot (``blender -b --python``).

The same scene as tests/test_preview_render.py (the armature built from a generated walk's ground
truth), rendered by Blender 4.3's Workbench; the sheet is checked here, outside Blender.
Skipped when ../shared/tools/blender-chroot or its chroot (/opt/vidmocap-trixie) is absent.
"""

import json
import subprocess

import numpy as np

from core.io.preview_sheet import read_image, tile_origin
from core.sample import render_case

from blender_chroot import MARKS, REPO, TOOL

pytestmark = MARKS

TILE = (160, 90)
SCRIPT = """
import json, sys
import bpy
import numpy as np
repo, folder, out = sys.argv[sys.argv.index("--") + 1:]
sys.path.insert(0, repo)
from core.io.formats import Skeleton3D
from core.body import JOINTS
from vidmocap_addon import armature, pipeline
from vidmocap_addon.preview_render import render_preview
gt = json.load(open(folder + "/gt.json"))
cam = gt["camera"]
r, t = np.array(cam["R_world_to_cam"]), np.array(cam["t_world_to_cam"])
xyz = np.stack([np.array(gt["joints"][j]["xyz_cam"]) for j in JOINTS], axis=1)
pipeline.reset_file()
clip = pipeline.load_clip(folder + "/clip.mp4", "walk")
skeleton = Skeleton3D(frames=np.array(gt["frames"]), xyz=xyz, focal_px=cam["focal_px"],
                      principal_point=np.array(cam["principal_point"]),
                      extra={"world": {"R_cam_to_world": r.T.tolist(),
                                       "t_cam_to_world": (-r.T @ t).tolist()}})
obj = armature.build(bpy.context, clip, skeleton, height_m=1.75)
scene = bpy.context.scene
result = render_preview(scene, obj, folder + "/clip.mp4", out, frames=4, resolution=(160, 90))
result["version"] = list(bpy.app.version)
result["camera_after"] = scene.camera.name
result["engine_after"] = scene.render.engine
result["objects"] = sorted(o.name for o in bpy.data.objects)
print("PREVIEW" + json.dumps(result))
"""


def test_preview_sheet_in_blender_4_3(tmp_path):
    folder = tmp_path / "walk"  # under /tmp: the chroot sees it at the same path
    render_case(str(folder), motion="walk", n_frames=10, image_size=(320, 180), seed=3)
    script = tmp_path / "preview.py"
    script.write_text(SCRIPT)
    out = tmp_path / "preview.png"
    done = subprocess.run([str(TOOL), "blender", "-b", "--python", str(script), "--", str(REPO),
                           str(folder), str(out)], cwd=REPO, capture_output=True, text=True,
                          timeout=600)
    text = done.stdout + done.stderr
    line = next((ln for ln in text.splitlines() if ln.startswith("PREVIEW")), None)
    assert done.returncode == 0 and line is not None, text
    result = json.loads(line[len("PREVIEW"):])
    assert result["version"][:2] == [4, 3]
    assert result["frames"] == [1, 4, 7, 10] and result["temporary_body"] is False
    assert result["camera_after"] == "VidMocap_walk_camera"
    assert result["engine_after"] != "BLENDER_WORKBENCH"  # the factory engine is put back
    assert result["objects"] == ["VidMocap_walk", "VidMocap_walk_body", "VidMocap_walk_camera",
                                 "VidMocap_walk_preview_camera"]
    sheet = read_image(out)
    assert sheet.shape == (2 * (90 + 4) + 4, 4 + 2 * (2 * 160 + 4) + 12 + 4, 3)
    for index in range(4):
        x, y = tile_origin(index, 1, TILE)
        render = sheet[y:y + TILE[1], x:x + TILE[0]].astype(np.int16)
        body = (render[..., 2] - render[..., 0] > 60) & (render[..., 2] > 90)
        assert body.mean() > 0.01, f"pair {index}: the body covers {body.mean():.4f} of the tile"
