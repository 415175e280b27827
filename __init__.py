"""The VidMocap Blender extension: this folder is the extension package; the add-on is vidmocap_addon."""

from .vidmocap_addon import register, unregister  # noqa: F401
