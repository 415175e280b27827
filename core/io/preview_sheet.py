"""A contact sheet of image pairs side by side: a clip's frame beside a render of the result.

Pure image work (OpenCV): the Blender side (vidmocap_addon.preview_render) renders the keyed
armature from a second camera and hands the pairs here. Layout: ``pairs_per_row`` pairs per row,
each pair as two tiles [left | right] of one common tile size, 4 px gaps, a thin bright bar
between the pairs of a row; every image is scaled to fit its tile with its aspect kept
(letterboxed), and images with an alpha channel are laid over the sheet's background.
"""


import cv2
import numpy as np

from ..errors import VidmocapError
from .overlay import _label, write_png

GAP_PX = 4
BACKGROUND_BGR = (32, 32, 32)
PAIR_BAR_BGR = (90, 90, 90)


def _as_bgr(image, background):
    """(H, W, 3) uint8 BGR from a BGR, BGRA or grey uint8 image; alpha is laid over background.

    out = alpha * colour + (1 - alpha) * background, alpha = A / 255.
    """
    image = np.asarray(image)
    if image.dtype != np.uint8 or image.ndim not in (2, 3):
        raise VidmocapError(f"preview sheet: expected uint8 images, got {image.dtype} "
                            f"of shape {image.shape}")
    if image.ndim == 2:
        return cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    if image.shape[2] == 3:
        return image
    if image.shape[2] != 4:
        raise VidmocapError(f"preview sheet: an image has {image.shape[2]} channels")
    alpha = image[..., 3:4].astype(np.float32) / 255.0
    colour = image[..., :3].astype(np.float32)
    out = alpha * colour + (1.0 - alpha) * np.asarray(background, np.float32)
    return np.clip(out + 0.5, 0, 255).astype(np.uint8)


def read_image(path):
    """The image file at ``path`` as it is stored: (H, W) grey, (H, W, 3) BGR or (H, W, 4) BGRA
    uint8 (16-bit files are scaled to 8 bits)."""
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise VidmocapError(f"{path}: not a readable image")
    if image.dtype == np.uint16:
        # 16 -> 8 bits: v8 = round(v16 / 257)
        image = np.round(image / 257.0).astype(np.uint8)
    return image


def fit_into_tile(image, tile_size, *, background=BACKGROUND_BGR):
    """(H, W, 3) uint8: ``image`` scaled to fit a W x H tile (aspect kept), centred, letterboxed.

    tile_size: (W, H) pixels; the image lands at ``fitted_box(image.shape, tile_size)``.
    """
    w, h = tile_size
    x0, y0, x1, y1 = fitted_box(np.asarray(image).shape, tile_size)
    tile = np.empty((h, w, 3), np.uint8)
    tile[:] = background
    bgr = _as_bgr(image, background)
    interpolation = cv2.INTER_AREA if x1 - x0 < bgr.shape[1] else cv2.INTER_LINEAR
    tile[y0:y1, x0:x1] = cv2.resize(bgr, (x1 - x0, y1 - y0), interpolation=interpolation)
    return tile


def fitted_box(image_shape, tile_size):
    """(x0, y0, x1, y1) int: where an image of shape (H, W, ...) lands in a W x H tile.

    scale = min(W_tile / W, H_tile / H), the scaled image centred.
    """
    w, h = tile_size
    ih, iw = image_shape[:2]
    scale = min(w / iw, h / ih)
    fw, fh = max(1, int(round(iw * scale))), max(1, int(round(ih * scale)))
    x0, y0 = (w - fw) // 2, (h - fh) // 2
    return x0, y0, x0 + fw, y0 + fh


def tile_origin(index, side, tile_size, *, pairs_per_row=2):
    """(x, y) pixels of the top-left corner of pair ``index``'s tile (side 0 left, 1 right)."""
    w, h = tile_size
    row, column = divmod(index, pairs_per_row)
    pair_width = 2 * w + GAP_PX
    # pairs are separated by 3 gaps: a gap, the bar (one gap wide), a gap
    x = GAP_PX + column * (pair_width + 3 * GAP_PX) + side * (w + GAP_PX)
    y = GAP_PX + row * (h + GAP_PX)
    return x, y


def compose_side_by_side(pairs, out_png, *, labels, tile_size=None, pairs_per_row=2,
                         background=BACKGROUND_BGR):
    """Write a PNG contact sheet of image pairs; returns the sheet's (W, H) in pixels.

    pairs: sequence of (left, right) uint8 images, (H, W, 3) BGR, (H, W, 4) BGRA or (H, W) grey,
    for example (clip frame, render from a second camera); out_png: path, written atomically;
    labels: one per pair, a str drawn on the left tile or a (left text, right text) tuple;
    tile_size: (W, H) of every tile, default the size of the first right-hand image;
    pairs_per_row: pairs side by side in one row of the sheet; background: BGR of the sheet,
    the letterbox bars and under transparent pixels.
    """
    pairs = list(pairs)
    labels = list(labels)
    if not pairs:
        raise VidmocapError(f"{out_png}: no image pairs to put on the preview sheet")
    if len(labels) != len(pairs):
        raise VidmocapError(f"{out_png}: {len(labels)} labels for {len(pairs)} image pairs")
    if pairs_per_row < 1:
        raise VidmocapError(f"{out_png}: pairs_per_row must be at least 1, not {pairs_per_row}")
    if tile_size is None:
        first_right = np.asarray(pairs[0][1])
        tile_size = (first_right.shape[1], first_right.shape[0])
    w, h = (int(v) for v in tile_size)
    columns = min(pairs_per_row, len(pairs))
    rows = -(-len(pairs) // pairs_per_row)
    right_edge = tile_origin(columns - 1, 1, (w, h), pairs_per_row=pairs_per_row)[0] + w
    sheet = np.empty((rows * (h + GAP_PX) + GAP_PX, right_edge + GAP_PX, 3), np.uint8)
    sheet[:] = background
    for index, (pair, label) in enumerate(zip(pairs, labels)):
        texts = (label, "") if isinstance(label, str) else tuple(label)
        for side, (image, text) in enumerate(zip(pair, texts)):
            tile = fit_into_tile(image, (w, h), background=background)
            if text:
                _label(tile, text, scale=max(0.4, h / 600.0))
            x, y = tile_origin(index, side, (w, h), pairs_per_row=pairs_per_row)
            sheet[y:y + h, x:x + w] = tile
        if index % pairs_per_row:  # a bar before every pair but the first of its row
            x, y = tile_origin(index, 0, (w, h), pairs_per_row=pairs_per_row)
            sheet[y:y + h, x - 2 * GAP_PX:x - GAP_PX] = PAIR_BAR_BGR
    write_png(out_png, sheet, "preview sheet")
    return sheet.shape[1], sheet.shape[0]
