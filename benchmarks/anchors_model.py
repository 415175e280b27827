"""Anchor: the BlazePose landmark model alone, on our crop, with no fusion ("model-alone").

What the landmark cue gives by itself, before any Kalman filter or morph-block joins it:
- frame one: the model runs on an upright square crop around the artist's markers (up = pelvis ->
  neck), then once more on MediaPipe's alignment crop of that answer (``crop_from_alignment``);
- every later frame: the model runs on the crop turned to the body's axis from the previous
  frame's alignment points (landmarks 33-34: the hips' centre and the extent point), the rule of
  MediaPipe's own tracking loop; nothing re-detects a lost person;
- each joint's offset from its landmark (or stand-in, ``core.tracks.landmarks.joints_from_landmarks``)
  is learned once on frame one, in the body's frame: axes along the hips' centre -> shoulders'
  centre and across it, lengths in that torso length, so the offset turns and scales with the body;
- the left/right labelling of each frame (the model's, or its mirror ``MIRROR``) is whichever
  puts the 12 limb joints nearest the previous frame's joints (frame one: nearest the markers).
Confidence: the landmark's visibility times the crop's pose presence (stand-ins: the presence).
"""

import numpy as np

from core.io.formats import Tracks
from core.tracks.landmarks import (LIMB_LANDMARK, MIRROR, LandmarkModel, crop_from_alignment,
                            crop_from_points, joints_from_landmarks)
from core.tracks.landmarks.blazepose import ALIGN_CENTRE, ALIGN_EXTENT
from core.tracks.landmarks.joints import HIPS, SHOULDERS
from core.body import JOINT_INDEX, JOINTS

LIMBS = [JOINT_INDEX[name] for name in LIMB_LANDMARK]
LIMB_INDEX = [LIMB_LANDMARK[name] for name in LIMB_LANDMARK]
FIRST_MARGIN = 1.25  # the frame-one crop: the markers' box times this


def body_frame(xy):
    """(origin (2,), axes (2, 2) rows = unit up and across, torso length) of landmarks (39, 2).

    up = (shoulders' centre - hips' centre) / torso; across = up turned by +90 degrees.
    """
    hips = xy[list(HIPS)].mean(axis=0)
    shoulders = xy[list(SHOULDERS)].mean(axis=0)
    d = shoulders - hips
    torso = max(float(np.hypot(*d)), 1e-6)
    up = d / torso
    return hips, np.array([up, [-up[1], up[0]]]), torso


def learn_offsets(xy, joints):
    """Each joint's offset from its anchor in the body frame, in torso lengths: (16, 2).

    xy: (39, 2) landmarks; joints: (16, 2) the marked joints. o_j = A (m_j - a_j) / torso.
    """
    _origin, axes, torso = body_frame(xy)
    return (np.asarray(joints, np.float64) - joints_from_landmarks(xy)) @ axes.T / torso


def place_joints(xy, offsets):
    """The 16 joints from landmarks (39, 2) and offsets (16, 2): p_j = a_j + torso A^T o_j."""
    _origin, axes, torso = body_frame(xy)
    return joints_from_landmarks(xy) + torso * offsets @ axes


def nearest_labelling(xy, reference):
    """The landmarks (39, 2) or their mirror, whichever's 12 limb landmarks lie nearer the
    reference joints (16, 2) in total; returns (landmark index order (39,), mirrored?)."""
    plain = np.arange(len(xy))
    cost = [np.linalg.norm(xy[order][LIMB_INDEX] - reference[LIMBS], axis=1).sum()
            for order in (plain, MIRROR)]
    return (MIRROR, True) if cost[1] < cost[0] else (plain, False)


def _confidence(landmarks, order):
    c = np.full(len(JOINTS), landmarks.pose_presence)
    c[LIMBS] = landmarks.visibility[order][LIMB_INDEX] * landmarks.pose_presence
    return np.clip(c, 0.0, 1.0)


def track_model_alone(source, markers, *, model=None):
    """Track the 16 markers through every frame of ``source`` with the landmark model alone.

    source: a core.io.video.VideoSource-like object; markers: core.io.formats.Markers on its first
    tracked frame; model: a LandmarkModel (default: loaded from the fetched file). Returns Tracks.
    """
    model = model or LandmarkModel()
    first, last = source.frame_range(markers.frame, None)
    count = last - first + 1
    xy = np.empty((count, len(JOINTS), 2))
    confidence = np.ones((count, len(JOINTS)))
    marked = np.asarray(markers.xy, np.float64)
    xy[0] = marked
    offsets = crop = None
    for k, (_number, image) in enumerate(source.frames(first, last)):
        if k == 0:
            up = marked[JOINT_INDEX["neck"]] - marked[JOINT_INDEX["pelvis"]]
            rough = model.run(image, crop_from_points(marked, up, margin=FIRST_MARGIN))
            landmarks = model.run(image, crop_from_alignment(rough.xy[ALIGN_CENTRE],
                                                             rough.xy[ALIGN_EXTENT]))
            order, _mirrored = nearest_labelling(landmarks.xy, marked)
            offsets = learn_offsets(landmarks.xy[order], marked)
        else:
            landmarks = model.run(image, crop)
            order, _mirrored = nearest_labelling(landmarks.xy, xy[k - 1])
            xy[k] = place_joints(landmarks.xy[order], offsets)
            confidence[k] = _confidence(landmarks, order)
        # the next frame's crop: MediaPipe's rule on this frame's alignment points
        crop = crop_from_alignment(landmarks.xy[ALIGN_CENTRE], landmarks.xy[ALIGN_EXTENT])
    return Tracks(image_size=tuple(source.size), fps=source.fps,
                  frames=np.arange(first, last + 1, dtype=np.int64), xy=xy, confidence=confidence)
