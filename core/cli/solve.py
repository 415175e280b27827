"""``solve`` and ``run`` commands of ``python -m core`` (the 3D half, core.skeleton.reconstruct).

    solve tracks.json --out skeleton.json [--focal-mm F --sensor-mm S | --focal-px F]
          [--height H] [--bvh out.bvh]
    run CLIP --markers M.json --out-dir D [--frames A:B] [same camera options]   track + solve
          (writes D/tracks.json, D/skeleton.json, D/skeleton.bvh)

Every option and output path is checked before any work; bad input raises VidmocapError (one
line, exit 2) and no file is written. Each ends with a summary on stdout: the files, the frames,
the share of joint-frames the tracker lost, the focal length used and where it came from.
"""

import os

from .common import (CLIP_HELP, FRAMES_HELP, check_output_file, check_output_folder,
                         check_positive, focal_origin, make_output_folder, open_track_inputs,
                         parse_frame_range, print_summary)
from ..errors import VidmocapError
from ..body import HEIGHT_RANGE_M


def add_camera_arguments(parser):
    parser.add_argument("--focal-mm", type=float, help="focal length in mm (needs --sensor-mm)")
    parser.add_argument("--sensor-mm", type=float, help="sensor width in mm (Blender's default 36)")
    parser.add_argument("--focal-px", type=float, help="focal length in pixels")
    parser.add_argument("--height", type=float, default=1.75,
                        help="the subject's standing height in metres, %g to %g (default 1.75)"
                             % HEIGHT_RANGE_M)


def check_solve_options(args):
    """The camera and height options of ``solve`` and ``run``, checked before any work:
    returns the core.skeleton.camera.CameraSpec they give."""
    from ..skeleton.camera import CameraSpec
    from ..body import check_height

    if args.focal_px is not None and (args.focal_mm is not None or args.sensor_mm is not None):
        raise VidmocapError("give the focal length either in mm (--focal-mm, --sensor-mm) or in "
                            "pixels (--focal-px), not both")
    if (args.focal_mm is None) != (args.sensor_mm is None):
        raise VidmocapError("a focal length in mm needs the sensor width in mm too "
                            "(--focal-mm F --sensor-mm S)")
    check_positive(args.focal_px, "--focal-px", "focal length")
    check_positive(args.focal_mm, "--focal-mm", "focal length")
    check_positive(args.sensor_mm, "--sensor-mm", "sensor width")
    check_height(args.height)
    return CameraSpec(focal_px=args.focal_px, focal_mm=args.focal_mm,
                      sensor_width_mm=args.sensor_mm)


def solve_tracks(tracks, camera, args):
    """Reconstruct ``tracks`` in 3D (core.skeleton.solve.solve); returns core.io.formats.Skeleton3D."""
    from ..progress import StderrProgress
    from ..skeleton.solve import solve

    return solve(tracks, camera=camera, height_m=args.height, progress=StderrProgress("solve"))


def write_skeleton_files(skeleton, tracks, skeleton_path, bvh_path):
    """Write skeleton.json and (``bvh_path`` not None) the BVH; returns the paths written."""
    from ..retarget.bvh import write_bvh
    from ..io.formats import write_skeleton

    write_skeleton(skeleton_path, skeleton)
    if not bvh_path:
        return [skeleton_path]
    write_bvh(bvh_path, skeleton, fps=tracks.fps)
    return [skeleton_path, bvh_path]


def focal_summary(skeleton, args):
    return f"{skeleton.focal_px:.0f} px, {focal_origin(skeleton.extra['focal'], args)}"


def solve_command(args):
    from ..io.formats import read_tracks

    camera = check_solve_options(args)
    check_output_file(args.out, "--out")
    if args.bvh is not None:
        check_output_file(args.bvh, "--bvh")
    tracks = read_tracks(args.tracks)
    skeleton = solve_tracks(tracks, camera, args)
    written = write_skeleton_files(skeleton, tracks, args.out, args.bvh)
    print_summary("solve", written, tracks, focal_line=focal_summary(skeleton, args))


# What ``run`` writes into its --out-dir
RUN_FILES = ("tracks.json", "skeleton.json", "skeleton.bvh")


def check_run_options(args):
    """Every option of ``run`` and its output folder, checked before any work: returns
    (CameraSpec, frame range (A or None, B or None))."""
    camera = check_solve_options(args)
    frames = parse_frame_range(args.frames) if args.frames else (None, None)
    check_output_folder(args.out_dir, "--out-dir")
    for name in RUN_FILES:
        if os.path.isdir(os.path.join(args.out_dir, name)):
            raise VidmocapError(f"{os.path.join(args.out_dir, name)}: a folder where run writes "
                                f"its {name}")
    return camera, frames


def run_command(args):
    from ..skeleton.calibrate import check_key_triangle
    from ..io.formats import write_tracks
    from ..skeleton.key_triangle import KEY_INDEX
    from ..progress import StderrProgress
    from ..skeleton.solve import check_tracks
    from ..tracks.tracker import marker_precision, stored_precision, track_clip

    camera, frames = check_run_options(args)
    source, markers, first, last, _keys = open_track_inputs(args.clip, args.markers, frames)
    # the key triangle of the solve is the markers' own (frame one of the tracks is the markers)
    check_key_triangle(markers.xy[KEY_INDEX], markers.frame)
    # the add-on's markers are float32: track and solve the numbers it holds (one path)
    markers.xy = marker_precision(markers.xy, markers.image_size)
    tracks = stored_precision(track_clip(source, markers, first=first, last=last,
                                         progress=StderrProgress("track"), detector=args.detector))
    check_tracks(tracks)
    skeleton = solve_tracks(tracks, camera, args)
    # every file after the whole work succeeded: a failed solve leaves no tracks.json behind
    make_output_folder(args.out_dir)
    tracks_path, skeleton_path, bvh_path = (os.path.join(args.out_dir, n) for n in RUN_FILES)
    write_tracks(tracks_path, tracks)
    written = write_skeleton_files(skeleton, tracks, skeleton_path, bvh_path)
    print_summary("run", [tracks_path] + written, tracks, focal_line=focal_summary(skeleton, args))


def add_parsers(sub):
    p = sub.add_parser("solve", help="reconstruct the 3D skeleton from 2D tracks")
    p.add_argument("tracks", help="tracks.json")
    p.add_argument("--out", required=True, help="skeleton.json to write")
    p.add_argument("--bvh", help="also write the skeleton's motion as BVH")
    add_camera_arguments(p)
    p.set_defaults(handler=solve_command)

    p = sub.add_parser("run", help="track the joints through a clip, then reconstruct in 3D")
    p.add_argument("clip", help=CLIP_HELP)
    p.add_argument("--markers", required=True, help="markers.json of the first frame")
    p.add_argument("--out-dir", required=True, help="folder for tracks.json, skeleton.json, .bvh")
    from .common import add_detector_argument
    add_detector_argument(p)
    add_camera_arguments(p)
    p.add_argument("--frames", metavar="A:B", help=FRAMES_HELP)
    p.set_defaults(handler=run_command)
