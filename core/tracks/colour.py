"""Foreground/background colour model (beyond the paper): keeps blocks off the background.

On the marked frame the pixels inside the body's blocks give a foreground colour histogram and
the pixels around the body (outside a widened body mask) a background histogram; both are
quantised to 16 levels per channel (4096 bins) and smoothed over neighbouring bins. Every
frame's working image is then mapped through the per-bin foreground probability

    p_fg(c) = h_fg(c) / (h_fg(c) + h_bg(c))     (each histogram normalised to sum 1)

which the morph-block match reads as a 4th channel.
"""

import cv2
import numpy as np
from scipy.ndimage import uniform_filter

LEVELS = 16
SHIFT = 4  # 256 / 16


def bin_index(image_u8):
    """(H, W, 3) uint8 -> (H, W) int32 bin numbers in 0..4095 (int32: what ``np.take`` reads
    fastest)."""
    q = image_u8 >> SHIFT
    # (q_B * 16 + q_G) * 16 + q_R
    return ((q[..., 0].astype(np.int32) << 8) | (q[..., 1].astype(np.int32) << 4)
            | q[..., 2])


def body_mask(shape_hw, segments, widths, scale=1.0):
    """A uint8 mask (H, W) of the union of rectangles around segments ((a, b) pairs of (2,)
    points) of the given widths x ``scale`` (pixels)."""
    mask = np.zeros(shape_hw, np.uint8)
    for (a, b), w in zip(segments, widths):
        d = np.asarray(b, float) - np.asarray(a, float)
        length = max(np.hypot(*d), 1e-6)
        n = np.array([-d[1], d[0]]) / length * (w * scale / 2.0)
        poly = np.array([a + n, b + n, b - n, a - n], np.float32)
        cv2.fillConvexPoly(mask, np.round(poly).astype(np.int32), 1)
    return mask


class ForegroundModel:
    """Per-colour foreground probability from frame-one body and background pixels.

    image_u8: (H, W, 3) working image (blurred) of the marked frame; inner: body mask (H, W);
    outer: widened body mask (H, W) (pixels outside it are background); smoothing: bins.
    """

    def __init__(self, image_u8, inner, outer, smoothing=3):
        bins = bin_index(image_u8)
        total = LEVELS ** 3
        fg = np.bincount(bins[inner > 0], minlength=total).astype(np.float64)
        bg = np.bincount(bins[outer == 0], minlength=total).astype(np.float64)
        fg = uniform_filter(fg.reshape(LEVELS, LEVELS, LEVELS), smoothing).ravel()
        bg = uniform_filter(bg.reshape(LEVELS, LEVELS, LEVELS), smoothing).ravel()
        fg /= max(fg.sum(), 1e-12)
        bg /= max(bg.sum(), 1e-12)
        eps = 1e-6
        # p_fg(c) = h_fg(c) / (h_fg(c) + h_bg(c))
        self.lut = ((fg + eps) / (fg + bg + 2 * eps)).astype(np.float32)

    def probability(self, image_u8):
        """(H, W) float32 foreground probability of every pixel."""
        return self.lut.take(bin_index(image_u8))
