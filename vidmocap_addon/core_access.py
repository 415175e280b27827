"""Finding the ``core`` package from inside the add-on, installed or not.

Inside the installed extension, ``core`` is a sibling of this package (``bl_ext.<repo>.vidmocap.core``).
From a checkout (the batch script, the tests with the bpy module) ``vidmocap_addon`` is a top-level
package and ``core`` is importable as the top-level ``core``. Core modules are imported on first use,
so the add-on registers (and its buttons explain themselves) even when a core module cannot load.
"""

import importlib
import traceback

_PARENT = __package__.rpartition(".")[0]  # "" from a checkout, the extension's package inside it
CORE_PACKAGE = f"{_PARENT}.core" if _PARENT else "core"


def core_module(name=None):
    """``core`` or ``core.<name>``; raises ``core.errors.VidmocapError`` naming what failed to load."""
    errors = importlib.import_module(f"{CORE_PACKAGE}.errors")
    full = CORE_PACKAGE if name is None else f"{CORE_PACKAGE}.{name}"
    try:
        return importlib.import_module(full)
    except ImportError as err:
        raise errors.VidmocapError(f"cannot load {full} ({err})") from None


def vidmocap_error():
    """The core's error class (``VidmocapError``)."""
    return importlib.import_module(f"{CORE_PACKAGE}.errors").VidmocapError


def skeleton_model():
    """``core.body`` (JOINTS, BONES, REST_POSE_UNIT, ...)."""
    return importlib.import_module(f"{CORE_PACKAGE}.body")


def report_failure(operator, err):
    """Report an exception in Blender's status bar: a VidmocapError as its one line; anything
    unexpected also prints its traceback to the console for a bug report."""
    if isinstance(err, vidmocap_error()):
        operator.report({'ERROR'}, str(err))
    else:
        traceback.print_exc()
        operator.report({'ERROR'}, f"VidMocap failed: {type(err).__name__}: {err}")
