"""The real Blender binary (Debian's 4.3 in ../shared/tools/blender-chroot) for the tests that
need one; ``MARKS`` skips them when the tool or its chroot is absent."""

import os
import pathlib

import pytest

REPO = pathlib.Path(__file__).resolve().parents[1]
TOOL = REPO.parent / "shared" / "tools" / "blender-chroot"
CHROOT = pathlib.Path(os.environ.get("VIDMOCAP_CHROOT", "/opt/vidmocap-trixie"))

MARKS = [
    pytest.mark.blender_binary,
    pytest.mark.slow,
    pytest.mark.skipif(not TOOL.exists() or not (CHROOT / "usr" / "bin" / "blender").exists(),
                       reason="needs ../shared/tools/blender-chroot and its chroot"),
]

# Python run inside Blender: every F-curve of an action, slotted (4.4+) or legacy (up to 4.3).
ACTION_CURVES = """
def action_curves(action):
    if hasattr(bpy.types, "ActionSlot"):
        return [c for layer in action.layers for strip in layer.strips
                for bag in strip.channelbags for c in bag.fcurves]
    return list(action.fcurves)
"""
