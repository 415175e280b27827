"""The VidMocap Blender extension: this folder is the extension package; the add-on is vidmocap_addon."""

# Blender imports this folder as the extension's package; a test runner may import the file on
# its own (pytest does, from a checkout whose folder name is not a Python name, e.g. vidmocap-main)
if __package__:
    from .vidmocap_addon import register, unregister  # noqa: F401
