"""Streamed video input: movies, image folders and patterns, frame ranges, errors, memory."""

import tracemalloc
import types

import cv2
import numpy as np
import pytest

from core.errors import VidmocapError
from core.io.video import open_video

W, H = 96, 64


def _grey(k):
    """Frame k (1-based) is a flat grey of level 20 k, with a white square moving right."""
    image = np.full((H, W, 3), 20 * k, dtype=np.uint8)
    image[20:36, 4 * k:4 * k + 16] = 255
    return image


def _write_movie(path, n, fps=25.0):
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (W, H))
    assert writer.isOpened()
    for k in range(1, n + 1):
        writer.write(_grey(k))
    writer.release()
    return path


def _write_images(folder, n, name="frame_{}.png"):
    folder.mkdir(exist_ok=True)
    for k in range(1, n + 1):
        cv2.imwrite(str(folder / name.format(k)), _grey(k))
    return folder


@pytest.fixture
def movie(tmp_path):
    return _write_movie(tmp_path / "clip.mp4", 10)


def test_movie_size_fps_count_and_frames(movie):
    source = open_video(movie)
    assert source.size == (W, H) and source.fps == 25.0 and source.frame_count == 10
    got = list(source.frames(3, 6))
    assert [n for n, _image in got] == [3, 4, 5, 6]
    for number, image in got:
        assert image.shape == (H, W, 3) and image.dtype == np.uint8
        # lossy codec: the flat grey level is kept to a few levels
        assert abs(float(np.median(image[50:, :, 1])) - 20 * number) < 6
    np.testing.assert_array_equal(source.read(5), got[2][1])
    assert open_video(movie, fps=12.0).fps == 12.0


def test_frames_stream_as_a_generator(movie):
    frames = open_video(movie).frames()
    assert isinstance(frames, types.GeneratorType)
    assert next(frames)[0] == 1
    assert [n for n, _image in frames] == list(range(2, 11))


def test_image_folder_in_natural_order(tmp_path):
    folder = _write_images(tmp_path / "shots", 12)
    (folder / "notes.txt").write_text("not an image")
    source = open_video(folder)
    assert source.size == (W, H) and source.frame_count == 12 and source.fps == 30.0
    # frame_2 before frame_10: natural order, not string order
    for number, image in source.frames(1, 12):
        np.testing.assert_array_equal(image, _grey(number))
    assert open_video(folder, fps=24.0).fps == 24.0


def test_printf_and_glob_patterns(tmp_path):
    folder = _write_images(tmp_path / "seq", 5, name="{:05d}.png")
    for pattern in (folder / "%05d.png", folder / "*.png"):
        source = open_video(pattern)
        assert source.frame_count == 5
        np.testing.assert_array_equal(source.read(4), _grey(4))


def test_image_folder_is_read_lazily(tmp_path):
    folder = _write_images(tmp_path / "lazy", 6, name="{:03d}.png")
    frames = open_video(folder).frames()
    assert next(frames)[0] == 1
    # a file broken after the start is only noticed when its frame is reached
    (folder / "005.png").write_bytes(b"broken")
    assert [next(frames)[0] for _ in range(3)] == [2, 3, 4]
    with pytest.raises(VidmocapError, match=r"005\.png: not a readable image"):
        next(frames)


@pytest.mark.parametrize("first, last", [(0, 3), (5, 3), (1, 11), (11, 12)])
def test_frame_range_errors_name_the_range(movie, first, last):
    source = open_video(movie)
    with pytest.raises(VidmocapError, match=rf"clip\.mp4: frame range {first}:{last} is empty or "
                                            r"outside the clip's frames 1:10"):
        list(source.frames(first, last))
    with pytest.raises(VidmocapError):
        source.frame_range(first, last)


def test_frame_range_defaults(movie):
    source = open_video(movie)
    assert source.frame_range() == (1, 10)
    assert source.frame_range(4) == (4, 10)
    assert source.frame_range(None, 2) == (1, 2)


def test_missing_and_unreadable_inputs(tmp_path):
    with pytest.raises(VidmocapError, match=r"nothere\.mp4: no such clip"):
        open_video(tmp_path / "nothere.mp4")
    (tmp_path / "text.mp4").write_text("this is not a movie")
    with pytest.raises(VidmocapError, match=r"text\.mp4: not a readable movie or image sequence"):
        open_video(tmp_path / "text.mp4")
    (tmp_path / "empty").mkdir()
    with pytest.raises(VidmocapError, match="folder holds no images"):
        open_video(tmp_path / "empty")
    with pytest.raises(VidmocapError, match="no images match"):
        open_video(tmp_path / "empty" / "%04d.png")
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / "0001.png").write_bytes(b"\x89PNG broken")
    with pytest.raises(VidmocapError, match=r"0001\.png: not a readable image"):
        open_video(tmp_path / "bad")


def test_memory_stays_flat_in_clip_length(tmp_path):
    """Streaming 300 frames of 320x240 (69 MB decoded) peaks at a few frames' worth."""
    path = tmp_path / "long.mp4"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 30.0, (320, 240))
    frame = np.zeros((240, 320, 3), np.uint8)
    for k in range(300):
        frame[:] = k % 200
        writer.write(frame)
    writer.release()
    source = open_video(path)
    tracemalloc.start()
    try:
        count = sum(1 for _ in source.frames())
        _current, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert count == 300
    assert peak < 10 * frame.nbytes
