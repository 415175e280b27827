"""``python -m core COMMAND ...``: the command line of the core (no Blender needed).

    track CLIP --markers M.json --out tracks.json [--frames A:B] [--keyframes K.json]
          [--detector on|fast|off]
    solve tracks.json --out skeleton.json [--focal-mm F --sensor-mm S | --focal-px F] [--height H]
          [--bvh out.bvh]
    run CLIP --markers M.json --out-dir D [--frames A:B] [--detector on|fast|off]
        [the camera options of solve]          track + solve
    demo --out-dir D                           the main job on the built-in sample clip
    batch FOLDER --out-dir D [--workers N | --scheduler tcp://HOST:8786] ...
                                               every clip of a folder (core/cli/batch.py)
    model fetch                                fetch the landmark model once (core.tracks.landmarks)

Every option and output path is checked before any work: bad input exits 2 with one line on
stderr naming the problem, and writes no output file. A command that worked ends with a short
summary on stdout (core.cli.common.print_summary).
"""

import argparse
import sys

from .common import (CLIP_HELP, FRAMES_HELP, add_detector_argument, check_output_file,
                     open_track_inputs, parse_frame_range, print_summary)
from ..errors import VidmocapError


def check_track_options(args):
    """Every option of ``track`` and its output path, checked before any work: returns the frame
    range (A or None, B or None)."""
    frames = parse_frame_range(args.frames) if args.frames else (None, None)
    check_output_file(args.out, "--out")
    return frames


def track_command(args):
    from ..io.formats import write_tracks
    from ..progress import StderrProgress
    from ..tracks.tracker import track_clip

    frames = check_track_options(args)
    source, markers, first, last, keyframes = open_track_inputs(args.clip, args.markers, frames,
                                                                args.keyframes)
    tracks = track_clip(source, markers, first=first, last=last, keyframes=keyframes,
                        progress=StderrProgress("track"), detector=args.detector)
    write_tracks(args.out, tracks)
    print_summary("track", [args.out], tracks)


class Parser(argparse.ArgumentParser):
    """argparse's parser with its errors in the one-line form of every other bad input."""

    def error(self, message):
        self.exit(2, f"vidmocap: error: {self.prog}: {message} (see {self.prog} --help)\n")


def build_parser():
    parser = Parser(prog="python -m core", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("track", help="track the 16 joints through a clip from frame-one markers")
    p.add_argument("clip", help=CLIP_HELP)
    p.add_argument("--markers", required=True, help="markers.json of the first frame")
    p.add_argument("--out", required=True, help="tracks.json to write")
    p.add_argument("--frames", metavar="A:B", help=FRAMES_HELP)
    p.add_argument("--keyframes", help="corrections on later frames (marker sets, any joints)")
    add_detector_argument(p)
    p.set_defaults(handler=track_command)

    from . import solve as cli_solve
    cli_solve.add_parsers(sub)
    from . import demo as cli_demo
    cli_demo.add_parsers(sub)
    from . import batch as cli_batch
    cli_batch.add_parsers(sub)
    from . import model as cli_model
    cli_model.add_parsers(sub)
    return parser


def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        code = args.handler(args)
    except VidmocapError as err:
        print(f"vidmocap: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("vidmocap: interrupted; no output written", file=sys.stderr)
        return 130
    return code or 0
