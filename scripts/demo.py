"""The main job on the built-in sample: video in, keyed armature out.

    python scripts/demo.py OUT_DIR [--frames N]          (with the bpy module installed)
    blender -b --python scripts/demo.py -- OUT_DIR [--frames N]

1. renders the built-in sample (core.sample: a person walking in a cluttered room) into
   OUT_DIR/sample/ with its frame-one markers and ground truth;
2. converts it as the headless command does (vidmocap_addon.pipeline.convert: track the 16
   joints, reconstruct in 3D, key an armature): OUT_DIR/result.blend, OUT_DIR/result.bvh, and
   OUT_DIR/preview.png, clip frames beside renders of the armature from a second camera;
3. writes the tracked joints as OUT_DIR/tracks.json, OUT_DIR/overlay.mp4 and
   OUT_DIR/contact_sheet.png, and prints the 2D and 3D scores against the sample's ground truth.
The sample's camera is known (as an artist's would be), so the solve uses its focal length.
"""

import argparse
import os
import sys

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)

import bpy  # noqa: E402

import vidmocap_addon  # noqa: E402
from core.cli import demo as cli_demo  # noqa: E402
from core.io import formats  # noqa: E402
from core.errors import VidmocapError  # noqa: E402
from core.progress import StderrProgress  # noqa: E402
from vidmocap_addon import clip_data, pipeline  # noqa: E402


def run(out_dir, n_frames):
    cli_demo.check_demo_options(argparse.Namespace(out_dir=out_dir, frames=n_frames),
                                out_dir_option="OUT_DIR")
    result = cli_demo.DemoResult(out_dir=out_dir)
    os.makedirs(out_dir, exist_ok=True)
    cli_demo.make_sample(result, n_frames=n_frames, progress=StderrProgress("render sample"))
    sample = result.sample
    files = {name: os.path.join(out_dir, name) for name in ("result.blend", "result.bvh",
                                                            "preview.png")}
    summary = pipeline.convert(bpy.context, sample.clip_path, sample.markers_path,
                               files["result.blend"], name="sample", bvh_path=files["result.bvh"],
                               sheet_path=files["preview.png"],
                               focal_px=float(sample.camera["focal_px"]),
                               progress=StderrProgress("track"))
    result.files.update({"keyed armature": files["result.blend"], "BVH": files["result.bvh"],
                         "second-camera preview": files["preview.png"]})
    result.tracks = clip_data.read_tracks(bpy.data.movieclips["sample"])
    tracks_path = os.path.join(out_dir, "tracks.json")
    formats.write_tracks(tracks_path, result.tracks)
    result.files["tracks"] = tracks_path
    cli_demo.draw_tracks(result, progress=StderrProgress("overlay"))
    cli_demo.score_tracks(result)
    cli_demo.score_skeleton(result, summary["skeleton"])
    print(f"{summary['frames']} frames keyed in {files['result.blend']}")
    cli_demo.print_summary(result)


def main():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
    parser = argparse.ArgumentParser(prog="scripts/demo.py", description=__doc__.split("\n")[0])
    parser.add_argument("out_dir", help="folder for the sample and the results")
    parser.add_argument("--frames", type=int, default=cli_demo.SAMPLE_FRAMES,
                        help=f"length of the sample in frames (default {cli_demo.SAMPLE_FRAMES})")
    args = parser.parse_args(argv)
    installed = hasattr(bpy.types.MovieClip, "vidmocap")
    if not installed:
        vidmocap_addon.register()
    try:
        run(os.path.abspath(args.out_dir), args.frames)
    except VidmocapError as err:
        print(f"vidmocap: error: {err}", file=sys.stderr)
        return 2
    finally:
        if not installed:
            vidmocap_addon.unregister()
    return 0


if __name__ == "__main__":
    sys.exit(main())
