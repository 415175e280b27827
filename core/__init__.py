"""vidmocap core: video to 3D skeleton, pure numpy/SciPy/OpenCV (no Blender).

Loaded as ``core`` from a checkout and as a subpackage of the Blender extension, so every import
inside is relative.
"""

from .errors import VidmocapError
from .body import BONES, JOINTS

__all__ = ["VidmocapError", "JOINTS", "BONES"]
