"""Optical flow for the tracker (core/tracks/flow.py): known motions recovered, and a fast limb
swing that the block search alone loses tracked with the flow on."""

import cv2
import numpy as np
import pytest
from test_tracker import REST, SIZE, render

from core.errors import VidmocapError
from core.io.formats import Markers
from core.body import JOINT_INDEX, JOINTS
from core.tracks.flow import BodyFlow
from core.tracks.tracker import TrackerOptions, track_clip


def texture(rng, shape, cells):
    """Smooth random grey-level texture (h, w) uint8 with features about ``cells`` px wide."""
    h, w = shape
    coarse = rng.uniform(30, 220, (h // cells + 2, w // cells + 2)).astype(np.float32)
    return cv2.resize(coarse, (w, h), interpolation=cv2.INTER_CUBIC).clip(0, 255).astype(np.uint8)


def test_segment_motion_recovers_a_translation(rng):
    image = texture(rng, (160, 200), 6)
    shift = np.array([2.5, -1.5])
    moved = cv2.warpAffine(image, np.float32([[1, 0, shift[0]], [0, 1, shift[1]]]), (200, 160),
                           borderMode=cv2.BORDER_REFLECT)
    flow = BodyFlow(scale=0.5)
    box = (20, 20, 180, 140)
    assert not flow.advance(image, box)          # no previous frame yet
    assert flow.advance(moved, box)
    d_anchors, d_tips = flow.segment_motion([(60.0, 50.0), (150.0, 40.0)],
                                            [(130.0, 110.0), (110.0, 120.0)], [16.0, 8.0])
    np.testing.assert_allclose(d_anchors, [shift, shift], atol=0.3)
    np.testing.assert_allclose(d_tips, [shift, shift], atol=0.3)


def test_segment_motion_recovers_a_bar_turning_about_its_anchor(rng):
    background = texture(rng, (200, 240), 8)
    bar_texture = texture(rng, (200, 240), 5)
    anchor, tip, width = np.array([80.0, 60.0]), np.array([150.0, 130.0]), 24.0

    def frame(angle_deg):
        turn = cv2.getRotationMatrix2D(tuple(anchor), -angle_deg, 1.0)  # clockwise on screen
        bar = cv2.warpAffine(bar_texture, turn, (240, 200), borderMode=cv2.BORDER_REFLECT)
        mask = np.zeros((200, 240), np.uint8)
        axis = (tip - anchor) / np.hypot(*(tip - anchor))
        corners = np.array([anchor - 10 * axis, tip + 10 * axis])
        ends = cv2.transform(corners[None], turn)[0]
        cv2.line(mask, tuple(np.round(ends[0]).astype(int)), tuple(np.round(ends[1]).astype(int)),
                 255, int(width))
        return np.where(mask > 0, bar, background)

    angle = 5.0
    # at full resolution: downscaled by 0.5 the same 24 px bar's motion comes out 0.73 x the
    # truth (DIS smooths a narrow moving bar into the still background around it)
    flow = BodyFlow(scale=1.0)
    box = (0, 0, 240, 200)
    flow.advance(frame(0.0), box)
    assert flow.advance(frame(angle), box)
    (d_anchor,), (d_tip,) = flow.segment_motion([anchor], [tip], [width])
    c, s = np.cos(np.radians(angle)), np.sin(np.radians(angle))
    truth_tip = anchor + np.array([[c, -s], [s, c]]) @ (tip - anchor) - tip   # about 8.6 px
    np.testing.assert_allclose(d_anchor, (0.0, 0.0), atol=0.3)
    np.testing.assert_allclose(d_tip, truth_tip, atol=0.5)


def test_no_field_for_a_box_under_eight_pixels(rng):
    image = texture(rng, (60, 60), 6)
    flow = BodyFlow(scale=0.5)
    flow.advance(image, (0, 0, 60, 60))
    assert not flow.advance(image, (10, 10, 20, 20))


def test_no_field_for_a_strip_too_thin_for_opencvs_pyramid(rng):
    """A box clipped to a thin strip at the frame's edge: OpenCV's DIS crashes the process on
    images under 16 rows (at the flow's scale), so such a box gets no field; 16 rows do."""
    image = texture(rng, (80, 480), 6)
    flow = BodyFlow(scale=0.5)
    flow.advance(image, (0, 0, 480, 80))
    assert not flow.advance(image, (0, 50, 400, 74))     # 200 x 12 at scale 0.5
    assert flow.advance(image, (0, 40, 400, 72))         # 200 x 16


def swing_pose(frame):
    """(16, 2) joints on 1-based ``frame``: the body drifts right 1.5 px/frame and the left arm
    swings out and back from the shoulder at 8 deg/frame, turning round every 6 frames (the
    wrist moves about 9 px a frame and stops dead at each turn)."""
    xy = np.array([REST[n] for n in JOINTS], np.float64)
    k = frame - 1
    xy[:, 0] += 1.5 * k
    phase = k % 12
    angle = np.radians(-8.0 * (phase if phase <= 6 else 12 - phase))
    rot = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    shoulder = xy[JOINT_INDEX["shoulder_l"]].copy()
    for name in ("elbow_l", "wrist_l"):
        xy[JOINT_INDEX[name]] = shoulder + rot @ (xy[JOINT_INDEX[name]] - shoulder)
    return xy


class SwingSource:
    """A VideoSource look-alike streaming the swinging figure (test_tracker's renderer)."""

    def __init__(self, rng, count=24):
        self.size, self.fps, self.frame_count = SIZE, 30.0, count
        self.rng = rng
        noise = rng.uniform(60, 110, (SIZE[1] // 8, SIZE[0] // 8, 3)).astype(np.float32)
        self.background = cv2.resize(noise, SIZE, interpolation=cv2.INTER_CUBIC)

    def frame_range(self, first=None, last=None):
        return 1 if first is None else first, self.frame_count if last is None else last

    def frames(self, first=None, last=None):
        first, last = self.frame_range(first, last)
        for number in range(first, last + 1):
            yield number, render(swing_pose(number), self.rng, self.background)


def arm_errors(seed, flow_share):
    source = SwingSource(np.random.default_rng(seed))
    markers = Markers(image_size=SIZE, frame=1, xy=swing_pose(1))
    tracks = track_clip(source, markers, options=TrackerOptions(flow_share=flow_share), detector="off")
    truth = np.array([swing_pose(f) for f in tracks.frames])
    arm = [JOINT_INDEX["elbow_l"], JOINT_INDEX["wrist_l"]]
    return np.hypot(*(tracks.xy[:, arm] - truth[:, arm]).transpose(2, 0, 1))


def test_flow_keeps_a_fast_swinging_arm():
    # with the flow every seed stays within 3.4 px. Without it, this seed's elbow was 17 px off
    # at a turn while the tracker's similarity ratio interpolated the frames around it (section
    # 3.2, the line between two frames cuts the turn's corner); the block search itself held it
    # within 2.4 px, and with the loss detector choosing what to interpolate it stays there
    seed = 20261218
    assert arm_errors(seed, 0.0).max() < 4.0
    assert arm_errors(seed, 0.5).max() < 4.0


def test_flow_options_out_of_range_are_refused(rng):
    markers = Markers(image_size=SIZE, frame=1, xy=swing_pose(1))
    with pytest.raises(VidmocapError, match="flow_share"):
        track_clip(SwingSource(rng, count=2), markers, options=TrackerOptions(flow_share=1.5), detector="off")
    with pytest.raises(VidmocapError, match="flow_scale"):
        track_clip(SwingSource(rng, count=2), markers, options=TrackerOptions(flow_scale=0.0), detector="off")
