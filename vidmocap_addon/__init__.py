"""VidMocap inside Blender: everything that touches bpy.

Each module in MODULES exposes ``CLASSES`` (a tuple of bpy classes, registered in order) and may
define ``after_register()`` / ``before_unregister()`` for what is not a class (properties on
Blender types, draw handlers, the command-line command). To add a module, add it to MODULES.
"""

import bpy

from . import cli, operators, overlay, panels, properties, retarget_ui

MODULES = (properties, operators, panels, overlay, cli, retarget_ui)

_register_classes, _unregister_classes = bpy.utils.register_classes_factory(
    tuple(cls for module in MODULES for cls in module.CLASSES))


def register():
    _register_classes()
    for module in MODULES:
        if hasattr(module, "after_register"):
            module.after_register()


def unregister():
    for module in reversed(MODULES):
        if hasattr(module, "before_unregister"):
            module.before_unregister()
    _unregister_classes()
