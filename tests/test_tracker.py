"""Tracker tests on a seeded synthetic figure: tracking, occlusion gaps, keyframes, the API,
the knee fold limit."""

import cv2
import numpy as np
import pytest

from core.errors import VidmocapError
from core.io.formats import Markers
from core.tracks.limb_fold import fold_hinge
from core.body import BONES, JOINT_INDEX, JOINTS
from core.tracks.plan import PARTS
from core.tracks.tracker import TrackerOptions, TrackingRun, interpolate_unreliable, track_clip

SIZE = (320, 260)
REST = {
    "head_top": (160, 30), "neck": (160, 62), "chest": (160, 90), "pelvis": (160, 138),
    "shoulder_l": (182, 74), "elbow_l": (190, 108), "wrist_l": (194, 140),
    "shoulder_r": (138, 74), "elbow_r": (130, 108), "wrist_r": (126, 140),
    "hip_l": (172, 142), "knee_l": (176, 188), "ankle_l": (178, 232),
    "hip_r": (148, 142), "knee_r": (144, 188), "ankle_r": (142, 232),
}
COLOURS = {  # BGR, one per bone so that every joint sits where two colours meet
    "spine": (40, 40, 200), "neck": (120, 160, 220), "head": (150, 190, 235),
    "clavicle_l": (40, 60, 190), "clavicle_r": (40, 60, 190),
    "upper_arm_l": (200, 90, 30), "forearm_l": (140, 190, 240),
    "upper_arm_r": (30, 170, 60), "forearm_r": (140, 190, 240),
    "hip_l": (70, 70, 70), "hip_r": (70, 70, 70),
    "thigh_l": (50, 50, 50), "shin_l": (40, 90, 120),
    "thigh_r": (90, 40, 110), "shin_r": (40, 90, 120),
}
DRAW_ORDER = ("spine", "neck", "head", "hip_l", "hip_r", "thigh_l", "shin_l", "thigh_r",
              "shin_r", "clavicle_l", "clavicle_r", "upper_arm_l", "forearm_l", "upper_arm_r",
              "forearm_r")
THICKNESS = {"spine": 34, "head": 26, "neck": 14, "clavicle_l": 10, "clavicle_r": 10,
             "hip_l": 12, "hip_r": 12}


def pose(frame, swing_deg=-3.0):
    """Joint positions (16, 2) on 1-based ``frame``: the body drifts right, the left arm swings
    ``swing_deg`` per frame about the shoulder (negative: outwards, away from the torso)."""
    xy = np.array([REST[n] for n in JOINTS], np.float64)
    xy[:, 0] += 1.5 * (frame - 1)
    angle = np.radians(swing_deg * (frame - 1))
    rot = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    sh = xy[JOINT_INDEX["shoulder_l"]].copy()
    for name in ("elbow_l", "wrist_l"):
        xy[JOINT_INDEX[name]] = sh + rot @ (xy[JOINT_INDEX[name]] - sh)
    return xy


def render(xy, rng, background, occluder=None, colours=COLOURS):
    image = background.copy()
    ends = {bone: (head, tail) for bone, head, tail in BONES}
    corners = [xy[JOINT_INDEX[n]] + d for n, d in
               (("shoulder_l", (6, -4)), ("hip_l", (6, 8)), ("hip_r", (-6, 8)),
                ("shoulder_r", (-6, -4)))]
    cv2.fillConvexPoly(image, np.round(corners).astype(np.int32), colours["spine"], cv2.LINE_AA)
    for bone in DRAW_ORDER:
        head, tail = ends[bone]
        a, b = xy[JOINT_INDEX[head]], xy[JOINT_INDEX[tail]]
        cv2.line(image, tuple(np.round(a).astype(int)), tuple(np.round(b).astype(int)),
                 colours[bone], THICKNESS.get(bone, 12), cv2.LINE_AA)
    if occluder is not None:
        x, y, w, h = occluder
        cv2.rectangle(image, (x, y), (x + w, y + h), (128, 128, 128), -1)
    noise = rng.normal(0.0, 6.0, image.shape)
    return np.clip(image + noise, 0, 255).astype(np.uint8)


class SyntheticSource:
    """A VideoSource look-alike streaming rendered frames (no file on disk)."""

    def __init__(self, rng, count=14, occluded=()):
        self.size, self.fps, self.frame_count = SIZE, 30.0, count
        self.rng = rng
        self.occluded = set(occluded)
        noise = rng.uniform(60, 110, (SIZE[1] // 8, SIZE[0] // 8, 3)).astype(np.float32)
        self.background = cv2.resize(noise, SIZE, interpolation=cv2.INTER_CUBIC)

    def frame_range(self, first=None, last=None):
        first = 1 if first is None else first
        last = self.frame_count if last is None else last
        if first < 1 or last > self.frame_count or first > last:
            raise VidmocapError(f"frame range {first}:{last} is empty")
        return first, last

    def frames(self, first=None, last=None):
        first, last = self.frame_range(first, last)
        for number in range(first, last + 1):
            xy = pose(number)
            occluder = None
            if number in self.occluded:
                wrist = xy[JOINT_INDEX["wrist_l"]]
                occluder = (int(wrist[0]) - 20, int(wrist[1]) - 30, 40, 50)
            yield number, render(xy, self.rng, self.background, occluder)


def markers_for(frame=1, xy=None):
    return Markers(image_size=SIZE, frame=frame, xy=pose(frame) if xy is None else xy)


def errors(tracks):
    truth = np.array([pose(f) for f in tracks.frames])
    return np.hypot(*(tracks.xy - truth).transpose(2, 0, 1))


def test_tracks_a_moving_figure(rng):
    tracks = track_clip(SyntheticSource(rng), markers_for(), detector="off")
    assert tracks.xy.shape == (14, 16, 2) and tracks.confidence.shape == (14, 16)
    assert np.all((tracks.confidence >= 0) & (tracks.confidence <= 1))
    err = errors(tracks)
    # within 4 px (a tenth of the 76 px torso is 7.6 px) for 95% of joint-frames
    assert np.mean(err <= 4.0) >= 0.95, np.round(err.max(axis=0), 1)
    assert err.max() < 12.0


def test_interpolate_unreliable_fills_a_gap_by_hand():
    xy = np.zeros((6, 1, 2))
    xy[:, 0, 0] = [0, 10, 99, 99, 40, 50]
    conf = np.array([[1.0], [1.0], [0.1], [0.2], [1.0], [1.0]])
    out = interpolate_unreliable(xy, conf, np.zeros_like(conf, bool), 0.5, max_gap=3)
    np.testing.assert_allclose(out[:, 0, 0], [0, 10, 20, 30, 40, 50])
    # a gap longer than max_gap, or one without a reliable frame after it, is left alone
    out = interpolate_unreliable(xy, conf, np.zeros_like(conf, bool), 0.5, max_gap=1)
    np.testing.assert_allclose(out[:, 0, 0], xy[:, 0, 0])
    conf[4:] = 0.0
    out = interpolate_unreliable(xy, conf, np.zeros_like(conf, bool), 0.5, max_gap=5)
    np.testing.assert_allclose(out[:, 0, 0], xy[:, 0, 0])


def test_occlusion_gap_is_low_confidence_and_interpolated(rng):
    source = SyntheticSource(rng, count=12, occluded=(6, 7))
    tracks = track_clip(source, markers_for(), options=TrackerOptions(max_gap=4), detector="off")
    wrist = JOINT_INDEX["wrist_l"]
    conf = tracks.confidence[:, wrist]
    assert conf[5:7].max() < conf[[3, 4, 8, 9]].min()
    err = errors(tracks)[:, wrist]
    # the occluded frames sit on the line between their reliable neighbours
    assert err[5:7].max() < 6.0, np.round(err, 1)
    assert np.median(err[8:]) < 4.0


def test_keyframe_correction_is_met_without_a_jump(rng):
    wrong = pose(1)
    wrong[JOINT_INDEX["wrist_l"]] += (9.0, -7.0)   # the artist's frame-one wrist was off
    key_frame = 8
    truth = pose(key_frame)[JOINT_INDEX["wrist_l"]]
    keyframes = {key_frame: {"wrist_l": tuple(truth)}}
    tracks = track_clip(SyntheticSource(rng), markers_for(xy=wrong), keyframes=keyframes, detector="off")
    wrist = JOINT_INDEX["wrist_l"]
    row = key_frame - 1
    np.testing.assert_allclose(tracks.xy[row, wrist], truth, atol=1e-9)
    assert tracks.confidence[row, wrist] == 1.0
    # no jump into the keyframe: the 11 px correction is spread over the frames before it, so
    # every step stays near the wrist's own motion (about 4.5 px/frame)
    steps = np.hypot(*np.diff(tracks.xy[:row + 1, wrist], axis=0).T)
    assert steps[-1] < 6.0 and steps.max() < 8.0, np.round(steps, 1)
    # the correction carries on: after the keyframe the wrist follows the truth
    assert np.max(errors(tracks)[row:, wrist]) < 4.0


class SleevedArmSource(SyntheticSource):
    """The figure with its left arm swinging in towards the torso (3 deg/frame), the arm
    covered on frame 1 by a sleeve of the torso's colour: its frame-one appearance is wrong."""

    def frames(self, first=None, last=None):
        first, last = self.frame_range(first, last)
        sleeved = dict(COLOURS, upper_arm_l=COLOURS["spine"], forearm_l=COLOURS["spine"])
        for number in range(first, last + 1):
            yield number, render(pose(number, 3.0), self.rng, self.background,
                                 colours=sleeved if number == 1 else COLOURS)


def test_keyed_limb_with_a_wrong_first_appearance_is_held(rng):
    key_frame = 7
    keyframes = {key_frame: {name: tuple(pose(key_frame, 3.0)[JOINT_INDEX[name]])
                             for name in ("elbow_l", "wrist_l")}}
    arm = [JOINT_INDEX["elbow_l"], JOINT_INDEX["wrist_l"]]
    seed = int(rng.integers(1 << 30))
    after = {}
    # the rise limit off in both runs: holding the shoulder, it also holds the arm on most
    # seeds by itself (measured on 4 seeds without the template share: 3.9-14.5 px off, the
    # shoulder 15-17 px against 18-23 px without the limit)
    for options in (TrackerOptions(keyframe_template_share=0.0, rise_weight=0.0),
                    TrackerOptions(rise_weight=0.0)):
        source = SleevedArmSource(np.random.default_rng(seed), count=16)
        tracks = track_clip(source, markers_for(xy=pose(1, 3.0)), keyframes=keyframes,
                            options=options, detector="off")
        truth = np.array([pose(f, 3.0) for f in tracks.frames])
        err = np.hypot(*(tracks.xy - truth).transpose(2, 0, 1))
        after[options.keyframe_template_share] = err[key_frame - 1:, arm]
    # the frame-one template (the torso-coloured sleeve) kept at half the cost pulls the arm
    # onto the torso a few frames after the keyframe (measured on 3 seeds: 10-20 px off) ...
    assert after[0.0].max() > 8.0, np.round(after[0.0], 1)
    # ... the keyframe's own appearance replacing it holds the arm (measured: within 5 px)
    assert after[1.0].max() < 7.0, np.round(after[1.0], 1)


def test_tracking_run_steps_and_partial_result(rng):
    run = TrackingRun(SyntheticSource(rng, count=6), markers_for(), first=1, last=6)
    steps = run.steps()
    assert next(steps) == (1, 6)
    assert next(steps) == (2, 6)
    partial = run.result()
    assert partial.frames.tolist() == [1, 2] and partial.xy.shape == (2, 16, 2)
    assert [s for s in steps] == [(3, 6), (4, 6), (5, 6), (6, 6)]
    assert run.result().frames.tolist() == list(range(1, 7))


def test_frame_range_and_marked_frame_must_agree(rng):
    with pytest.raises(VidmocapError, match="frame 3"):
        TrackingRun(SyntheticSource(rng), markers_for(), first=3)
    with pytest.raises(VidmocapError, match="empty"):
        TrackingRun(SyntheticSource(rng), markers_for(), first=1, last=40)


def test_foreground_model_separates_body_from_background(rng):
    from core.tracks.colour import ForegroundModel, body_mask
    image = np.zeros((60, 80, 3), np.uint8)
    image[:] = (40, 160, 40)                      # green field
    image[20:40, 30:50] = (30, 30, 200)           # a red body
    image = np.clip(image + rng.normal(0, 4, image.shape), 0, 255).astype(np.uint8)
    segment = [(np.array([40.0, 22.0]), np.array([40.0, 38.0]))]
    inner = body_mask(image.shape[:2], segment, [20.0], 0.6)
    outer = body_mask(image.shape[:2], segment, [20.0], 2.0)
    p = ForegroundModel(image, inner, outer).probability(image)
    assert p[25:35, 35:45].min() > 0.9
    assert p[:10].max() < 0.1


def test_fold_hinge_by_hand():
    anchor, parent = np.zeros(2), np.array([0.0, -10.0])      # the thigh points up from the knee
    limit = np.cos(np.radians(40.0))
    at_20 = 10.0 * np.array([np.sin(np.radians(20.0)), -np.cos(np.radians(20.0))])
    points = np.array([[0.0, 10.0], [10.0, 0.0], [0.0, -5.0], at_20,
                       10.0 * np.array([np.sin(np.radians(40.0)), -np.cos(np.radians(40.0))])])
    out = fold_hinge(points, anchor, parent, limit)
    # straight (180 deg) and 90 deg: no cost; folded flat (0 deg): 1; 20 deg: on the cosine
    np.testing.assert_allclose(out, [0.0, 0.0, 1.0, (np.cos(np.radians(20.0)) - limit)
                                     / (1.0 - limit), 0.0], atol=1e-12)


def test_fold_limit_applies_to_the_shins_only():
    limited = sorted(part.tip for part in PARTS if part.min_fold_deg > 0)
    assert limited == ["ankle_l", "ankle_r"]


def test_shin_search_pays_for_folding_onto_the_thigh(rng):
    """The shin's fold cost (x the part's typical D in the prior): nothing for a straight or a
    right-angled knee, fold_weight for a shin folded flat onto its thigh; the forearm has no
    fold limit."""
    run = TrackingRun(SyntheticSource(rng, count=2), markers_for(), options=TrackerOptions())
    steps = run.steps()
    next(steps)
    xy = run.xy[0]
    by_tip = {state.tip: state for state in run.parts}
    knee, hip = xy[JOINT_INDEX["knee_l"]], xy[JOINT_INDEX["hip_l"]]
    shin = by_tip[JOINT_INDEX["ankle_l"]]
    fold = run._limit_cost(shin, knee, xy, np.zeros(2))
    thigh = hip - knee
    side = np.array([-thigh[1], thigh[0]])
    out = fold(np.array([knee - thigh, knee + side, knee + 0.5 * thigh]))
    np.testing.assert_allclose(out, [0.0, 0.0, TrackerOptions().fold_weight], atol=1e-12)
    assert run._limit_cost(by_tip[JOINT_INDEX["wrist_l"]], xy[JOINT_INDEX["elbow_l"]], xy,
                          np.zeros(2)) is None


def shin_pose(frame):
    """``pose`` with the right shin foreshortened on frame 1 (0.3 of its length: the knee bent
    towards the camera) and growing linearly back to its full length by frame 5."""
    xy = pose(frame)
    knee, ankle = JOINT_INDEX["knee_r"], JOINT_INDEX["ankle_r"]
    share = 0.3 + 0.7 * min(1.0, (frame - 1) / 4)
    xy[ankle] = xy[knee] + share * (xy[ankle] - xy[knee])
    return xy


class ShortShinSource(SyntheticSource):
    def frames(self, first=None, last=None):
        first, last = self.frame_range(first, last)
        for number in range(first, last + 1):
            yield number, render(shin_pose(number), self.rng, self.background)


def test_foreshortened_shin_borrows_the_opposite_shins_appearance(rng):
    ankle = JOINT_INDEX["ankle_r"]
    seed = int(rng.integers(1 << 30))
    err = {}
    for below in (0.0, TrackerOptions().borrow_shin_below):
        run = TrackingRun(ShortShinSource(np.random.default_rng(seed)),
                          markers_for(xy=shin_pose(1)),
                          options=TrackerOptions(borrow_shin_below=below))
        for _ in run.steps():
            pass
        assert run.borrowed == ([] if below == 0.0 else ["ankle_r"])
        truth = np.array([shin_pose(f) for f in run.frames])
        err[below] = np.hypot(*(run.result().xy - truth).transpose(2, 0, 1))
    off, on = err[0.0], err[TrackerOptions().borrow_shin_below]
    # the marked length's prior and the stretched frame-one template keep the ankle at the
    # marked length: measured 26.6-29.3 px short from frame 7 on (6 seeds) ...
    assert off[6:, ankle].min() > 20.0, np.round(off[:, ankle], 1)
    # ... the left shin's template and length follow the shin out (measured 2.0-5.2 px there)
    assert on[6:, ankle].max() < 6.5, np.round(on[:, ankle], 1)
    assert np.delete(on, ankle, axis=1).max() < 8.0


def test_borrow_shin_below_is_range_checked():
    for bad in (-0.1, 1.0):
        with pytest.raises(VidmocapError, match="borrow_shin_below"):
            TrackerOptions(borrow_shin_below=bad)
