"""The marked person's look (core.tracks.fusion.identity) on painted figures with known colours,
and the fused run through a person passing in front (a stand-in model answering on whoever is
in front, as the real one does): the answers on the other person are refused, the joints coast
at the marked person's own velocity, and the frames between are interpolated once they are
found again."""

import cv2
import numpy as np
import pytest

from core.body import JOINT_INDEX, JOINTS
from core.io.formats import Markers
from core.tracks.fusion import identity, run as fused
from test_fusion import TruthModel

J = JOINT_INDEX
# a standing figure, pelvis at the origin, 70 px from the pelvis to the neck
POSE = {"head_top": (0, -95), "neck": (0, -70), "chest": (0, -50), "pelvis": (0, 0),
        "shoulder_l": (16, -66), "shoulder_r": (-16, -66), "elbow_l": (21, -40),
        "elbow_r": (-21, -40), "wrist_l": (23, -14), "wrist_r": (-23, -14), "hip_l": (10, 0),
        "hip_r": (-10, 0), "knee_l": (12, 40), "knee_r": (-12, 40), "ankle_l": (12, 80),
        "ankle_r": (-12, 80)}
BASE = np.array([POSE[n] for n in JOINTS], np.float64)
# BGR clothes: trunk, arms, legs
RED_BLUE = ((40, 40, 200), (90, 170, 230), (150, 60, 30))
GREEN_WHITE = ((60, 170, 60), (40, 40, 40), (235, 235, 235))
BONES = [("shoulder_l", "elbow_l", 1), ("elbow_l", "wrist_l", 1), ("shoulder_r", "elbow_r", 1),
         ("elbow_r", "wrist_r", 1), ("hip_l", "knee_l", 2), ("knee_l", "ankle_l", 2),
         ("hip_r", "knee_r", 2), ("knee_r", "ankle_r", 2)]


def _paint(image, xy, clothes):
    """Draw a figure (joints xy (16, 2) px) in clothes (trunk, arms, legs BGR) into image."""
    quad = xy[[J["shoulder_l"], J["shoulder_r"], J["hip_r"], J["hip_l"]]]
    cv2.fillConvexPoly(image, np.round(quad).astype(np.int32), clothes[0])
    for a, b, k in BONES:
        cv2.line(image, tuple(np.round(xy[J[a]]).astype(int)), tuple(np.round(xy[J[b]]).astype(int)),
                 clothes[k], 9)
    cv2.circle(image, tuple(np.round(0.5 * (xy[J["head_top"]] + xy[J["neck"]])).astype(int)), 13,
               (120, 150, 200), -1)


def _background(rng, size=(320, 240)):
    w, h = size
    return np.clip(128 + rng.normal(0, 6, (h, w, 3)), 0, 255).astype(np.uint8)


def _lab(bgr):
    return cv2.cvtColor(np.float32([[bgr]]) / 255.0, cv2.COLOR_BGR2Lab)[0, 0]


def test_region_colours_read_the_painted_clothes(rng):
    image = _background(rng)
    xy = BASE + (160, 120)
    _paint(image, xy, RED_BLUE)
    colours = identity.region_colours(image, xy)
    assert colours.shape == (5, 3)
    # trunk, upper arms, forearms, thighs, shins: each its clothes' colour (the noise is
    # confined to the background)
    for k, clothes in enumerate((0, 1, 1, 2, 2)):
        np.testing.assert_allclose(colours[k], _lab(RED_BLUE[clothes]), atol=0.5)


def test_someone_else_is_far_and_the_own_arm_across_the_trunk_is_not(rng):
    image = _background(rng)
    marked, other = BASE + (90, 120), BASE + (230, 120)
    _paint(image, marked, RED_BLUE)
    _paint(image, other, GREEN_WHITE)
    look = identity.Look(identity.region_colours(image, marked))
    assert look.distance(identity.region_colours(image, marked)) < 1.0
    assert look.distance(identity.region_colours(image, other)) > fused.LOOK_GATE
    # the marked person's forearm across the trunk changes the trunk alone
    crossed = marked.copy()
    crossed[J["wrist_l"]] = marked[J["pelvis"]] + (-8, -30)
    image2 = _background(rng)
    _paint(image2, crossed, RED_BLUE)
    assert look.distance(identity.region_colours(image2, crossed)) < 2.0
    # one limb region off the body (a model's answer with a leg on the floor beside it)
    # changes that region alone
    off = marked.copy()
    off[[J["knee_l"], J["ankle_l"]]] += (40, 0)
    assert look.distance(identity.region_colours(image, off)) < 2.0


def test_the_adapted_reference_follows_a_slow_change_and_ignores_a_doubtful_answer():
    first = np.array([[50, 40, 20], [60, 5, 30], [60, 5, 30], [30, 0, -30], [30, 0, -30]],
                     np.float32)
    look = identity.Look(first)
    shifted = first + (0, 6, 0)   # dE 6 on every region: taken, and taught
    look.adapt(shifted, look.distance(shifted))
    np.testing.assert_allclose(look.adapted, first + (0, 0.6, 0), atol=1e-5)
    far = first + (0, 30, 0)      # dE 30: not taught
    look.adapt(far, look.distance(far))
    np.testing.assert_allclose(look.adapted, first + (0, 0.6, 0), atol=1e-5)
    np.testing.assert_allclose(look.first, first)


def test_the_adapted_reference_learns_only_the_regions_that_match():
    # an answer whose trunk and arms match (a shared shirt) while its thighs and shins are
    # someone else's trousers: taken (the median matches), but only the matching regions learn
    first = np.array([[50, 40, 20], [60, 5, 30], [60, 5, 30], [30, 0, -30], [30, 0, -30]],
                     np.float32)
    look = identity.Look(first)
    other = first + np.array([[0, 4, 0], [0, 4, 0], [0, 4, 0], [0, 25, 25], [0, 25, 25]],
                             np.float32)
    assert look.distance(other) < identity.ADAPT_BELOW
    look.adapt(other, look.distance(other))
    np.testing.assert_allclose(look.adapted[:3], first[:3] + (0, 0.4, 0), atol=1e-5)
    np.testing.assert_allclose(look.adapted[3:], first[3:], atol=1e-5)


class _Crowd:
    """A clip of the marked figure walking right at 5 px a frame while another walks left at
    4 px a frame in front of it (drawn over it), frames 1..24 at 320 x 240; ``answers`` are
    what a model answers: the other person's joints where they cover the marked one (their
    pelvises less than 30 px apart; a tracker taking those answers drifts off by 0.3 torso)."""

    def __init__(self, rng, n=24):
        self.size, self.fps, self.frame_count = (320, 240), 30.0, n
        t = np.arange(n, dtype=np.float64)
        self.marked = BASE[None] + np.stack([90 + 5.0 * t, np.full(n, 120.0)], 1)[:, None]
        self.other = BASE[None] + np.stack([250 - 4.0 * t, np.full(n, 125.0)], 1)[:, None]
        background = _background(rng)
        self.images, self.answers, self.covered = [], [], []
        for k in range(n):
            image = background.copy()
            _paint(image, self.marked[k], RED_BLUE)
            _paint(image, self.other[k], GREEN_WHITE)
            self.images.append(image)
            covered = abs(self.other[k, J["pelvis"], 0] - self.marked[k, J["pelvis"], 0]) < 30
            self.covered.append(covered)
            self.answers.append(self.other[k] if covered else self.marked[k])
        self.covered = np.array(self.covered)

    def frame_range(self, first=None, last=None):
        return (first or 1, last or self.frame_count)

    def frames(self, first=None, last=None):
        first, last = self.frame_range(first, last)
        for number in range(first, last + 1):
            yield number, self.images[number - 1]


def _answering(clip):
    """A stand-in landmark model answering on each frame of ``clip`` with ``clip.answers``."""
    return TruthModel(clip, np.asarray(clip.answers, np.float64))


def test_the_track_coasts_behind_a_person_passing_in_front_and_is_found_again(rng):
    crowd = _Crowd(rng)
    hidden = np.flatnonzero(crowd.covered)
    assert 3 <= len(hidden) <= 8 and hidden[0] > 10   # the crossing is mid-clip
    run = fused.FusedRun(crowd, Markers(crowd.size, 1, crowd.marked[0]),
                         model=_answering(crowd))
    for _ in run.steps():
        pass
    tracks = run.result()
    torso = 70.0
    err = np.hypot(*(tracks.xy - crowd.marked).transpose(2, 0, 1)) / torso
    # the answers on the one in front were refused: those frames are not trusted ...
    assert np.all(tracks.confidence[hidden] <= fused.COAST_CONF + 1e-9)
    # ... and the joints stayed on the marked person, moving at its own pace behind the other
    assert np.all(err[hidden] < 0.1), err[hidden]
    pelvis_x = tracks.xy[hidden, J["pelvis"], 0]
    np.testing.assert_allclose(np.diff(pelvis_x), 5.0, atol=0.5)
    # found again, and held to the end
    assert np.all(err[hidden[-1] + 1:] < 0.1)
    assert np.max(err) < 0.2


def test_a_key_just_after_the_crossing_tracks_back_through_the_hidden_frames(rng):
    # the artist keys the whole marked body two frames after the crossing: the run tracking
    # back from the key meets the hidden frames (few rows of its own) and coasts through them
    crowd = _Crowd(rng)
    hidden = np.flatnonzero(crowd.covered)
    key_frame = int(hidden[-1]) + 3
    keys = {key_frame: {name: crowd.marked[key_frame - 1, j].tolist()
                        for j, name in enumerate(JOINTS)}}
    run = fused.FusedRun(crowd, Markers(crowd.size, 1, crowd.marked[0]),
                         model=_answering(crowd), keyframes=keys)
    for _ in run.steps():
        pass
    tracks = run.result()
    np.testing.assert_allclose(tracks.xy[key_frame - 1], crowd.marked[key_frame - 1])
    err = np.hypot(*(tracks.xy - crowd.marked).transpose(2, 0, 1)) / 70.0
    assert np.max(err) < 0.2


class _Changing(_Crowd):
    """The marked figure alone, walking right at 1 px a frame, 40 frames; from frame 8 on its
    clothes change colour at once (a turn showing another side, the light): the model answers
    on it throughout."""

    def __init__(self, rng, n=40):
        self.size, self.fps, self.frame_count = (320, 240), 30.0, n
        t = np.arange(n, dtype=np.float64)
        self.marked = BASE[None] + np.stack([90 + 1.0 * t, np.full(n, 120.0)], 1)[:, None]
        background = _background(rng)
        self.images = []
        for k in range(n):
            image = background.copy()
            _paint(image, self.marked[k], RED_BLUE if k < 7 else GREEN_WHITE)
            self.images.append(image)
        self.answers = list(self.marked)


def test_a_look_that_changes_for_good_is_learned_again_after_a_while(rng):
    clip = _Changing(rng)
    run = fused.FusedRun(clip, Markers(clip.size, 1, clip.marked[0]), model=_answering(clip))
    for _ in run.steps():
        pass
    tracks = run.result()
    err = np.hypot(*(tracks.xy - clip.marked).transpose(2, 0, 1)) / 70.0
    # the new look is refused at first (someone else, for all the tracker knows) ...
    assert np.all(tracks.confidence[8:12] <= fused.COAST_CONF + 1e-9)
    # ... the body coasts on at its pace, and after LOOK_PATIENCE frames the new look is its own
    back = 8 + fused.LOOK_PATIENCE + 1
    assert np.all(tracks.confidence[back:].mean(axis=1) > 0.5)
    assert np.max(err[2:]) < 0.1
