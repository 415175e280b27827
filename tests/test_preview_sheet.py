"""Known-answer tests of the side-by-side preview sheet (core.io.preview_sheet, no Blender)."""

import numpy as np
import pytest

from core.errors import VidmocapError
from core.io.preview_sheet import (BACKGROUND_BGR, GAP_PX, compose_side_by_side, fitted_box,
                                read_image, tile_origin)


def _solid(w, h, bgr, alpha=None):
    image = np.empty((h, w, 3 if alpha is None else 4), np.uint8)
    image[..., :3] = bgr
    if alpha is not None:
        image[..., 3] = alpha
    return image


def test_layout_alpha_and_letterbox(tmp_path):
    tile = (80, 45)
    render = _solid(80, 45, (200, 20, 10), alpha=255)
    render[:, :40, 3] = 0  # the left half transparent
    render[:, 40:60, 3] = 128  # a band half covered
    square = _solid(30, 30, (10, 200, 10))  # letterboxed into the 80 x 45 tile
    pairs = [(_solid(160, 90, (0, 0, 250)), render), (square, render), (square, render)]
    out = tmp_path / "sheet.png"
    size = compose_side_by_side(pairs, out, labels=["", ("", ""), ""], pairs_per_row=2)
    sheet = read_image(out)
    # 2 pairs per row: 4 + (2 * 80 + 4) + 3 * 4 + (2 * 80 + 4) + 4 wide, 2 rows of 45 + 4
    assert size == (348, 2 * (45 + GAP_PX) + GAP_PX) and sheet.shape == (102, 348, 3)
    assert tile_origin(1, 1, tile) == (4 + 164 + 12 + 84, 4)
    assert tile_origin(2, 0, tile) == (4, 4 + 49)
    x, y = tile_origin(0, 0, tile)
    assert tuple(sheet[y + 20, x + 40]) == (0, 0, 250)  # the scaled clip frame
    x, y = tile_origin(0, 1, tile)
    assert tuple(sheet[y + 20, x + 10]) == BACKGROUND_BGR  # transparent: the background
    assert tuple(sheet[y + 20, x + 70]) == (200, 20, 10)  # opaque
    # half covered: 128/255 colour + 127/255 background
    expected = np.round(128 / 255 * np.array([200, 20, 10]) + 127 / 255 * np.array(BACKGROUND_BGR))
    assert np.abs(sheet[y + 20, x + 50].astype(int) - expected).max() <= 1
    # the square fills the tile's height, centred, with background bars left and right
    assert fitted_box(square.shape, tile) == (17, 0, 62, 45)
    x, y = tile_origin(1, 0, tile)
    assert tuple(sheet[y + 20, x + 40]) == (10, 200, 10)
    assert tuple(sheet[y + 20, x + 5]) == BACKGROUND_BGR
    # the sheet's unused last slot stays background
    x, y = tile_origin(3, 0, tile)
    assert (sheet[y:y + 45, x:x + 164] == BACKGROUND_BGR).all()


def test_labels_are_drawn_and_inputs_checked(tmp_path):
    pair = (_solid(64, 36, (128, 128, 128)), _solid(64, 36, (128, 128, 128)))
    out = tmp_path / "labels.png"
    compose_side_by_side([pair], out, labels=[("frame 7", "view +60 deg")])
    sheet = read_image(out)
    for side in (0, 1):
        x, y = tile_origin(0, side, (64, 36))
        corner = sheet[y:y + 14, x:x + 40]
        assert (corner.max(axis=2) > 240).any() and (corner.max(axis=2) < 10).any()
        assert (sheet[y + 30, x + 60] == 128).all()  # away from the label: the image
    with pytest.raises(VidmocapError, match="2 labels for 1 image pairs"):
        compose_side_by_side([pair], tmp_path / "x.png", labels=["a", "b"])
    with pytest.raises(VidmocapError, match="no image pairs"):
        compose_side_by_side([], tmp_path / "x.png", labels=[])
    with pytest.raises(VidmocapError, match="expected uint8 images"):
        compose_side_by_side([(pair[0].astype(np.float32), pair[1])], tmp_path / "x.png",
                             labels=["a"])
    assert not (tmp_path / "x.png").exists()
    with pytest.raises(VidmocapError, match="not a readable image"):
        read_image(tmp_path / "missing.png")
