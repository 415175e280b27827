"""``solve`` and ``run`` commands of ``python -m core`` (the 3D half, core.reconstruct).

    solve tracks.json --out skeleton.json [--focal-mm F --sensor-mm S | --focal-px F]
          [--height H] [--bvh out.bvh]
    run CLIP --markers M.json --out-dir D [same camera options]   track + solve
          (writes D/tracks.json, D/skeleton.json, D/skeleton.bvh)

Bad input raises VidmocapError (one line, exit 2) before any file is written.
"""

import os
import sys

from .errors import VidmocapError


def add_camera_arguments(parser):
    parser.add_argument("--focal-mm", type=float, help="focal length in mm (needs --sensor-mm)")
    parser.add_argument("--sensor-mm", type=float, help="sensor width in mm (Blender's default 36)")
    parser.add_argument("--focal-px", type=float, help="focal length in pixels")
    parser.add_argument("--height", type=float, default=1.75,
                        help="the subject's standing height in metres (default 1.75)")


def camera_from_args(args):
    from .camera import CameraSpec

    if args.focal_px is not None and (args.focal_mm is not None or args.sensor_mm is not None):
        raise VidmocapError("give the focal length either in mm (--focal-mm, --sensor-mm) or in "
                            "pixels (--focal-px), not both")
    return CameraSpec(focal_px=args.focal_px, focal_mm=args.focal_mm,
                      sensor_width_mm=args.sensor_mm)


def solve_and_write(tracks, args, skeleton_path, bvh_path):
    from .bvh import write_bvh
    from .formats import write_skeleton
    from .progress import StderrProgress
    from .reconstruct import solve

    camera = camera_from_args(args)
    camera.focal_in_pixels(tracks.image_size)  # reject a bad camera before the long work
    skeleton = solve(tracks, camera=camera, height_m=args.height,
                     progress=StderrProgress("solve"))
    focal = skeleton.extra["focal"]
    if focal["source"] != "given":
        print(f"solve: focal length {focal['source']}: {skeleton.focal_px:.0f} px",
              file=sys.stderr)
    write_skeleton(skeleton_path, skeleton)
    if bvh_path:
        write_bvh(bvh_path, skeleton, fps=tracks.fps)


def solve_command(args):
    from .formats import read_tracks

    tracks = read_tracks(args.tracks)
    solve_and_write(tracks, args, args.out, args.bvh)


def run_command(args):
    from .formats import check_marker_image_size, read_markers, write_tracks
    from .progress import StderrProgress
    from .reconstruct import check_tracks
    from .tracker import marker_precision, stored_precision, track_clip
    from .video import open_video

    camera_from_args(args)
    source = open_video(args.clip)
    markers = read_markers(args.markers)
    check_marker_image_size(markers, source.size, args.markers)
    # the add-on's markers are float32: track and solve the numbers it holds (one path)
    markers.xy = marker_precision(markers.xy, markers.image_size)
    tracks = stored_precision(track_clip(source, markers, progress=StderrProgress("track"),
                                         detector=args.detector))
    check_tracks(tracks)
    os.makedirs(args.out_dir, exist_ok=True)
    write_tracks(os.path.join(args.out_dir, "tracks.json"), tracks)
    solve_and_write(tracks, args, os.path.join(args.out_dir, "skeleton.json"),
                    os.path.join(args.out_dir, "skeleton.bvh"))


def add_parsers(sub):
    p = sub.add_parser("solve", help="reconstruct the 3D skeleton from 2D tracks")
    p.add_argument("tracks", help="tracks.json")
    p.add_argument("--out", required=True, help="skeleton.json to write")
    p.add_argument("--bvh", help="also write the skeleton's motion as BVH")
    add_camera_arguments(p)
    p.set_defaults(handler=solve_command)

    p = sub.add_parser("run", help="track the joints through a clip, then reconstruct in 3D")
    p.add_argument("clip", help="movie file, image folder or image pattern")
    p.add_argument("--markers", required=True, help="markers.json of the first frame")
    p.add_argument("--out-dir", required=True, help="folder for tracks.json, skeleton.json, .bvh")
    from .cli import add_detector_argument
    add_detector_argument(p)
    add_camera_arguments(p)
    p.set_defaults(handler=run_command)
