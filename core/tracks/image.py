"""The images the tracker searches: a blurred crop around the body and, beside its colours,
the foreground probability of the body's colour model (core.tracks.colour).

    body_crop(image, xy, margin_ratio, presmooth_sigma) -> (crop, offset)
    marked_foreground(image, xy, px_per_height, presmooth_sigma) -> ForegroundModel
    working_image(image, xy, foreground, presmooth_sigma) -> (work, offset)

Images are OpenCV BGR uint8 (H, W, 3); xy are the 16 joints (16, 2) float64 in frame pixels;
offsets are the crop's top-left corner (2,) float64 in frame pixels.
"""

import cv2
import numpy as np

from ..body import JOINT_INDEX
from .colour import ForegroundModel, body_mask
from .plan import PARTS, anatomical_length

NECK, PELVIS = JOINT_INDEX["neck"], JOINT_INDEX["pelvis"]
# the search's crop reaches this many torso lengths (+ 16 px) beyond the skeleton; the
# foreground model's background sample reaches further
SEARCH_MARGIN_RATIO = 0.8
BACKGROUND_MARGIN_RATIO = 1.2
# the body mask's inner (body) and outer (beyond it: background) widths, times each part's
INNER_WIDTH, OUTER_WIDTH = 0.6, 2.0


def body_crop(image, xy, margin_ratio, presmooth_sigma):
    """Crop around the body, ``margin_ratio`` torso lengths (+ 16 px) wider than the skeleton
    on every side (the search never leaves it), blurred by a Gaussian of ``presmooth_sigma``
    px (0: none): ((h, w, 3) uint8, offset)."""
    h, w = image.shape[:2]
    margin = margin_ratio * max(float(np.hypot(*(xy[PELVIS] - xy[NECK]))), 10.0) + 16.0
    x0 = int(max(np.floor(np.min(xy[:, 0]) - margin), 0))
    y0 = int(max(np.floor(np.min(xy[:, 1]) - margin), 0))
    x1 = int(min(np.ceil(np.max(xy[:, 0]) + margin), w))
    y1 = int(min(np.ceil(np.max(xy[:, 1]) + margin), h))
    crop = image[y0:y1, x0:x1]
    if presmooth_sigma > 0:
        crop = cv2.GaussianBlur(crop, (0, 0), presmooth_sigma)
    return crop, np.array([x0, y0], np.float64)


def marked_foreground(image, xy, px_per_height, presmooth_sigma):
    """Colour model of body against background from the marked frame (core.tracks.colour):
    the body is the parts' blocks between the marked joints (widths from each part's width
    ratio, px_per_height the body's image scale in px per unit of height)."""
    crop, offset = body_crop(image, xy, BACKGROUND_MARGIN_RATIO, presmooth_sigma)
    segments, widths = [], []
    for part in PARTS:
        a, b = xy[JOINT_INDEX[part.anchor]] - offset, xy[JOINT_INDEX[part.tip]] - offset
        anatomical = px_per_height * anatomical_length(part.anchor, part.tip)
        marked = float(np.hypot(*(b - a)))
        segments.append((a, b))
        widths.append(part.width_ratio * (marked if part.width_follows_length else anatomical))
    inner = body_mask(crop.shape[:2], segments, widths, INNER_WIDTH)
    outer = body_mask(crop.shape[:2], segments, widths, OUTER_WIDTH)
    return ForegroundModel(crop, inner, outer)


def working_image(image, xy, foreground, presmooth_sigma):
    """The search's image around the body at xy: (h, w, 3 or 4) float32, colours 0..255 and,
    with a ForegroundModel (else None), the foreground probability 0..1 as a 4th channel;
    and its offset."""
    crop, offset = body_crop(image, xy, SEARCH_MARGIN_RATIO, presmooth_sigma)
    if foreground is None:
        return crop.astype(np.float32), offset
    # B, G, R and a 4th channel (255, overwritten) in one pass, then the probability
    work = cv2.cvtColor(crop, cv2.COLOR_BGR2BGRA).astype(np.float32)
    work[..., 3] = foreground.probability(crop)
    return work, offset
