"""The learned landmark cue: BlazePose GHUM "full" through OpenCV's DNN module.

In:  a BGR image (H, W, 3) uint8 and a square, rotated crop around the person (``Crop``).
Out: ``Landmarks`` - the model's 39 landmarks in image pixels with their visibility and
     presence, its metric 3D world landmarks, and the crop's pose presence.

``model`` finds, fetches (``python -m core model fetch``) and checks the model file;
``blazepose`` builds the crop, runs the network and maps its outputs back to the image.
No new run-time dependency: the network runs in the OpenCV the add-on already ships.
"""

from .blazepose import (Crop, Landmarks, LandmarkModel, ModelUnreadable, crop_from_alignment, crop_from_points,
                        LANDMARK_NAMES)
from .joints import LIMB_LANDMARK, MIRROR, joints_from_landmarks
from .model import MODEL_FILE, fetch_model, find_model, model_dir

__all__ = ["Crop", "Landmarks", "LandmarkModel", "ModelUnreadable", "crop_from_alignment", "crop_from_points",
           "LANDMARK_NAMES", "LIMB_LANDMARK", "MIRROR", "joints_from_landmarks", "MODEL_FILE", "fetch_model", "find_model", "model_dir"]
