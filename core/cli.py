"""``python -m core COMMAND ...``: the command line of the core (no Blender needed).

    track CLIP --markers M.json --out tracks.json [--frames A:B] [--keyframes K.json]
          [--detector on|off]
    solve tracks.json --out skeleton.json [--focal-mm F --sensor-mm S | --focal-px F] [--height H]
          [--bvh out.bvh]
    run CLIP --markers M.json --out-dir D      track + solve [--detector on|off]
    demo --out-dir D                           the main job on the built-in sample clip
    model fetch                                fetch the landmark model once (core.landmarks)

Bad input exits 2 with one line on stderr naming the problem, and writes no output file.
"""

import argparse
import sys

from .errors import VidmocapError


def parse_frame_range(text):
    """'A:B' (either side may be empty) -> (A or None, B or None); raises VidmocapError."""
    first, sep, last = text.partition(":")
    try:
        if not sep:
            raise ValueError
        a = int(first) if first.strip() else None
        b = int(last) if last.strip() else None
    except ValueError:
        raise VidmocapError(f"--frames {text!r}: expected A:B, e.g. 1:120") from None
    if a is not None and b is not None and a > b:
        raise VidmocapError(f"--frames {text}: the frame range is empty")
    return a, b


def track_command(args):
    from .formats import check_inside, check_marker_image_size, read_keyframes, read_markers, write_tracks
    from .progress import StderrProgress
    from .tracker import track_clip
    from .video import open_video

    source = open_video(args.clip)
    markers = read_markers(args.markers)
    check_marker_image_size(markers, source.size, args.markers)
    first, last = parse_frame_range(args.frames) if args.frames else (None, None)
    first, last = source.frame_range(first if first is not None else markers.frame, last)
    if markers.frame != first:
        raise VidmocapError(f"{args.markers}: marked on frame {markers.frame}, but tracking "
                            f"starts on frame {first}")
    keyframes = read_keyframes(args.keyframes) if args.keyframes else None
    for frame, points in (keyframes or {}).items():
        check_inside(points, source.size, args.keyframes, frame)
    tracks = track_clip(source, markers, first=first, last=last, keyframes=keyframes,
                        progress=StderrProgress("track"), detector=args.detector)
    write_tracks(args.out, tracks)


def add_detector_argument(parser):
    parser.add_argument("--detector", choices=("on", "off"), default="on",
                        help="on: fuse the landmark model with the paper's tracker (needs "
                             "`python -m core model fetch` once); off: the paper's tracker alone")


def build_parser():
    parser = argparse.ArgumentParser(prog="python -m core", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("track", help="track the 16 joints through a clip from frame-one markers")
    p.add_argument("clip", help="movie file, image folder or image pattern (frames/%%05d.png)")
    p.add_argument("--markers", required=True, help="markers.json of the first frame")
    p.add_argument("--out", required=True, help="tracks.json to write")
    p.add_argument("--frames", help="frame range A:B, 1-based, inclusive")
    p.add_argument("--keyframes", help="corrections on later frames (marker sets, any joints)")
    add_detector_argument(p)
    p.set_defaults(handler=track_command)

    from . import cli_solve
    cli_solve.add_parsers(sub)
    from . import cli_demo
    cli_demo.add_parsers(sub)
    from . import cli_model
    cli_model.add_parsers(sub)
    return parser


def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        args.handler(args)
    except VidmocapError as err:
        print(f"vidmocap: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("vidmocap: interrupted; no output written", file=sys.stderr)
        return 130
    return 0
