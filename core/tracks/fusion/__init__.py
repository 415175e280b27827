"""The fused 2D tracker: the paper's Kalman + morph-block tracker with a learned landmark cue.

In:  a clip (``core.io.video.VideoSource``), the artist's 16 markers on the first frame
     (``core.io.formats.Markers``), optional keyframes {frame: {joint: (x, y)}}, and the landmark
     model (``core.tracks.landmarks.LandmarkModel``).
Out: ``core.io.formats.Tracks``: per frame the 16 joints (pixels), their confidence, the model's
     pose presence (``model_presence``) and its 3D of our joints (``model_xyz``).

The markers choose the person, the joint definitions and the sides; the model gives per-frame
evidence that does not drift; the Kalman filter and the blocks carry the joints through frames
where the model is unsure or not run; keyframes correct what is left. Per frame (``steps``):
predict -> crop and run the model -> measure with the blocks -> fuse -> check the skeleton ->
update, head -> trunk -> limbs. ``sides`` chooses the left/right labelling, ``definitions``
places our joints on the landmarks, ``identity`` tells the marked person's answers from someone
else's. ``run.FusedRun`` strings them together; docs/tracker.md describes the whole.
"""

from .run import FusedRun

__all__ = ["FusedRun"]
