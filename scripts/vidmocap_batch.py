"""The headless command from a checkout, without installing the extension.

    blender -b --python scripts/vidmocap_batch.py -- run CLIP --markers M.json --out result.blend
    blender -b --python scripts/vidmocap_batch.py -- run FOLDER --out-dir D [--bvh]
    python scripts/vidmocap_batch.py -- run ...        (the same with the bpy module)

Arguments after ``--`` are those of ``blender -b -c vidmocap`` (see vidmocap_addon/cli.py); the
exit code is the command's: 0 all converted, 1 a clip failed, 2 a bad command line.
"""

import os
import sys

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)

import bpy  # noqa: E402

import vidmocap_addon  # noqa: E402
from vidmocap_addon import cli  # noqa: E402


def main():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    installed = hasattr(bpy.types.MovieClip, "vidmocap")  # the extension is enabled already
    if not installed:
        vidmocap_addon.register()
    try:
        return cli.main(argv)
    finally:
        if not installed:
            vidmocap_addon.unregister()


if __name__ == "__main__":
    sys.exit(main())
