"""``python -m core model fetch|path``: the landmark model file, fetched once.

    model fetch [--wheel mediapipe-0.10.21-....whl]   download (or read) the wheel, take the model
                                                      out, check its SHA-256, store it
    model path                                        print the checked model's path (exit 2 if none)

The folder is $VIDMOCAP_MODEL_DIR, else the platform's user cache folder + vidmocap.
"""

import sys

from ..tracks.landmarks import model


def fetch_command(args):
    path = model.fetch_model(wheel=args.wheel, log=lambda line: print(line, file=sys.stderr))
    print(f"landmark model: {path} (SHA-256 {model.MODEL_SHA256[:16]}..., licence beside it)")


def path_command(args):
    print(model.find_model())


def add_parsers(sub):
    p = sub.add_parser("model", help="the landmark model file (BlazePose GHUM full): fetch it once")
    verbs = p.add_subparsers(dest="verb", required=True)
    f = verbs.add_parser("fetch", help="download the model once into the model folder")
    f.add_argument("--wheel", help="a mediapipe 0.10.21 wheel already on disk (no download)")
    f.set_defaults(handler=fetch_command)
    q = verbs.add_parser("path", help="print the path of the checked model file")
    q.set_defaults(handler=path_command)
