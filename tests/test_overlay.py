"""Overlay pictures of tracks: skeleton drawing, the overlay movie and the contact sheet."""

import os

import cv2
import numpy as np
import pytest

from core.errors import VidmocapError
from core.io.overlay import (FALLBACK_FOURCC, H264_FOURCC, LEFT_BGR, RIGHT_BGR, confidence_colour,
                          contact_sheet_frames, draw_skeleton, fourcc_text, subject_box,
                          write_contact_sheet, write_overlay_video)
from core.body import JOINT_INDEX
from core.sample import render_case
from core.io.video import open_video


@pytest.fixture(scope="module")
def case(tmp_path_factory):
    return render_case(tmp_path_factory.mktemp("overlay"), n_frames=14, image_size=(320, 180),
                       seed=11)


def test_confidence_colours_run_red_yellow_green():
    assert confidence_colour(0.0) == (0, 0, 255)
    assert confidence_colour(0.5) == (0, 255, 255)
    assert confidence_colour(1.0) == (0, 200, 0)
    assert confidence_colour(7.0) == (0, 200, 0)
    assert confidence_colour(float("nan")) == (150, 150, 150)


def test_draw_skeleton_colours_bones_by_side_and_joints_by_confidence():
    image = np.zeros((200, 200, 3), np.uint8)
    xy = np.full((16, 2), np.nan)
    # one long left forearm and one right shin, far apart
    xy[JOINT_INDEX["elbow_l"]] = (20, 20)
    xy[JOINT_INDEX["wrist_l"]] = (20, 120)
    xy[JOINT_INDEX["knee_r"]] = (150, 20)
    xy[JOINT_INDEX["ankle_r"]] = (150, 120)
    confidence = np.ones(16)
    confidence[JOINT_INDEX["wrist_l"]] = 0.0
    draw_skeleton(image, xy, confidence, scale=1.0)
    assert tuple(image[70, 20]) == LEFT_BGR
    assert tuple(image[70, 150]) == RIGHT_BGR
    assert tuple(image[120, 20]) == (0, 0, 255)  # the unsure wrist is red
    assert tuple(image[20, 150]) == (0, 200, 0)  # the sure knee is green
    assert image[:, 60:120].max() == 0  # NaN joints draw nothing


def test_overlay_video_has_every_tracked_frame(case, tmp_path):
    tracks = case.truth_tracks()
    keep = slice(3, 11)  # frames 4..11 only
    tracks.frames, tracks.xy, tracks.confidence = (tracks.frames[keep], tracks.xy[keep],
                                                   tracks.confidence[keep])
    path = tmp_path / "overlay.mp4"
    calls, notes = [], []
    fourcc = write_overlay_video(case.clip_path, tracks, path, reference=case.xy[keep],
                                 progress=lambda done, total: calls.append((done, total)),
                                 note=notes.append)
    assert fourcc in (H264_FOURCC, FALLBACK_FOURCC)
    assert len(notes) == (fourcc == FALLBACK_FOURCC)
    movie = open_video(path)
    assert movie.size == (320, 180) and movie.frame_count == 8 and movie.fps == 30.0
    assert calls[-1] == (8, 8)
    # the drawn skeleton differs from the plain frame around the pelvis
    plain = open_video(case.clip_path).read(4).astype(int)
    drawn = movie.read(1).astype(int)
    x, y = np.round(case.xy[3, JOINT_INDEX["pelvis"]]).astype(int)
    assert np.abs(drawn[y - 2:y + 3, x - 2:x + 3] - plain[y - 2:y + 3, x - 2:x + 3]).mean() > 20
    assert [p.name for p in tmp_path.iterdir()] == ["overlay.mp4"]


def _opencv_writes_h264(tmp_path, size):
    """Whether this OpenCV can write H.264 at all, tried here without core.io.overlay."""
    path = str(tmp_path / "h264-probe.mp4")
    writer = cv2.VideoWriter(path, cv2.VideoWriter_fourcc(*"avc1"), 30.0, size)
    opened = writer.isOpened()
    if opened:
        for _ in range(3):
            writer.write(np.full((size[1], size[0], 3), 128, np.uint8))
    writer.release()
    capture = cv2.VideoCapture(path)
    read = capture.read()[0]
    codec = fourcc_text(capture.get(cv2.CAP_PROP_FOURCC)).lower()
    capture.release()
    if os.path.exists(path):
        os.remove(path)
    return opened and read and codec in ("avc1", "h264")


def test_overlay_video_is_h264_where_opencv_can_write_it_else_mp4v_with_a_note(case, tmp_path,
                                                                               capfd):
    """Browsers and QuickTime play H.264, not MPEG-4 Part 2: the movie is H.264 whenever this
    OpenCV's FFmpeg can write it; otherwise mp4v, and one line on stderr says so."""
    path = tmp_path / "out" / "overlay.mp4"
    capfd.readouterr()
    write_overlay_video(case.clip_path, case.truth_tracks(), path)
    captured = capfd.readouterr()
    capture = cv2.VideoCapture(str(path))
    codec = fourcc_text(capture.get(cv2.CAP_PROP_FOURCC)).lower()
    frames = int(capture.get(cv2.CAP_PROP_FRAME_COUNT))
    capture.release()
    assert frames == 14
    if _opencv_writes_h264(tmp_path, (320, 180)):
        assert codec in ("avc1", "h264") and captured.err == ""
    else:  # the opencv-python wheels: no H.264 encoder in their FFmpeg
        assert codec in ("fmp4", "mp4v")
        lines = captured.err.strip().splitlines()
        assert len(lines) == 1 and "no H.264 encoder" in lines[0] and str(path) in lines[0]
    assert captured.out == ""
    assert sorted(p.name for p in path.parent.iterdir()) == ["overlay.mp4"]


def test_overlay_refuses_tracks_of_another_size(case, tmp_path):
    tracks = case.truth_tracks()
    tracks.image_size = (640, 360)
    with pytest.raises(VidmocapError, match=r"the tracks are for a 640x360 image, the clip is "
                                            r"320x180"):
        write_overlay_video(case.clip_path, tracks, tmp_path / "o.mp4")
    assert list(tmp_path.iterdir()) == []


def test_contact_sheet_grid_and_frames(case, tmp_path):
    path = tmp_path / "sheet.png"
    shown = write_contact_sheet(case.clip_path, case.truth_tracks(), path, n=6, columns=3,
                                tile_width=160, reference=case.xy)
    assert shown == [1, 4, 6, 9, 11, 14]
    sheet = cv2.imread(str(path))
    tile_height = 90  # 160 wide at the clip's 16:9
    assert sheet.shape == (2 * tile_height + 3 * 4, 3 * 160 + 4 * 4, 3)
    # each tile carries its frame-number label: a dark box with white text in its corner
    label = sheet[4:20, 4:60]
    assert (label.max(axis=2) > 200).any() and (label.max(axis=2) < 10).mean() > 0.5
    assert [p.name for p in tmp_path.iterdir()] == ["sheet.png"]


def test_contact_sheet_frame_choice():
    assert contact_sheet_frames(np.arange(1, 101), 5).tolist() == [1, 26, 51, 75, 100]
    assert contact_sheet_frames(np.arange(10, 13), 12).tolist() == [10, 11, 12]


def test_subject_box_keeps_aspect_and_ignores_wild_points():
    xy = np.zeros((50, 16, 2)) + [400.0, 300.0]
    xy[:, :, 1] += np.linspace(-60, 60, 16)  # a 120 px tall figure
    xy[0, 0] = (5000.0, -4000.0)  # one lost joint
    x0, y0, x1, y1 = subject_box(xy, (960, 540), aspect=16 / 9)
    assert (x1 - x0) / (y1 - y0) == pytest.approx(16 / 9, rel=0.02)
    assert x0 < 400 < x1 and y0 < 240 and y1 > 360 and x1 - x0 < 480
    assert subject_box(np.full((3, 16, 2), np.nan), (960, 540), aspect=1.0) == (0, 0, 960, 540)


def test_unwritable_destination_is_a_one_line_error(case, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(VidmocapError, match=r"file/sheet\.png: cannot write"):
        write_contact_sheet(case.clip_path, case.truth_tracks(), blocker / "sheet.png")
