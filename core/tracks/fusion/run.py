"""``FusedRun``: the fused tracker as a run that can be stepped (a Blender modal operator) or
run through; the steps themselves are in ``steps``."""

import copy
from collections import deque
from dataclasses import dataclass

import numpy as np

from ...errors import VidmocapError
from ...io.formats import Tracks
from ..kalman import ConstantAccelerationKalman
from ..morph_block import BlockModel, BlockShape, sample_block
from ...body import JOINT_INDEX, JOINTS
from ..geometry import interpolate_unreliable, pixels_per_height
from ..image import working_image
from ..inputs import run_inputs
from ..landmarks import crop_from_alignment
from ..landmarks.blazepose import ALIGN_CENTRE, ALIGN_EXTENT
from ..plan import PARTS, anatomical_length
from ..options import POINT_ERROR
from ..smoothing import smooth_tracks
from . import identity, sides, steps
from .definitions import JointDefinitions
from .steps import ANCHOR, FUSE_STAGES, FrameState, torso_of

# a frame's landmarks count (for re-learning, for the crop) above this pose presence
PRESENT = 0.5
# Kalman noise (equations 1-2) in torso lengths: acceleration q, measurement r
KALMAN_Q = 0.01
KALMAN_R = 0.03
PRESMOOTH_SIGMA = 1.0
ADAPT_RATE = 0.1
SAMPLE_SPACING_PX = 2.5
MAX_ROWS, MAX_COLS = 16, 8
# low-confidence runs of at most MAX_GAP frames are interpolated (section 3.2)
INTERPOLATE_BELOW = 0.25
MAX_GAP = 6
# an answer whose look (``identity.Look``: the colours of the trunk and limbs) lies further than
# LOOK_GATE (dE) from the marked person's lies on someone else, such as a person passing in
# front: it is refused, and until an answer is taken again the marked person is hidden and the
# joints coast, the whole skeleton at the trunk's median velocity over COAST_HISTORY frames
# before the last COAST_SKIP (the last frames' answers may already have been pulled towards the
# one in front), at confidence COAST_CONF; once found again, the frames between are interpolated
LOOK_GATE = 17.0
COAST_HISTORY = 10
COAST_SKIP = 5
COAST_CONF = 0.1
# while the person is lost and both crops' answers lie on someone else (or on nobody), crops
# SEARCH_SHIFT torso lengths either side of the prediction's are tried as well
SEARCH_SHIFT = 1.0
# frame one: the model reads the marked body on FIRST_READS crops, the first around the markers
# (the crop the tracking goes on with) and each next one the alignment crop of the answer before
# it (``crop_from_alignment``); the definitions and the sides start from the first answer unless
# another lies nearer the markers by more than FIRST_MARGIN torso lengths (``steps.marker_fit``):
# a small change of crop can flip the model's reading of a hard pose, front for back
FIRST_READS = 3
FIRST_MARGIN = 0.05
# after LOOK_PATIENCE hidden frames, an answer within the body gate of where the body coasted
# to is taken whatever its look, and the look is learned again from it
LOOK_PATIENCE = 20
TRUNK = [JOINT_INDEX[n] for n in ("neck", "pelvis", "shoulder_l", "shoulder_r", "hip_l", "hip_r")]
# a key reaches back over at most KEY_SPREAD frames before it (tracked again backwards)
KEY_SPREAD = 10
# a keyed joint's correction (the key minus where the landmarks put it) is carried on to the
# frames after the key (and before it, in the backward pass), fading as exp(-frames / KEY_HOLD),
# until the model's own answer lies nearer the prediction than the corrected one
KEY_HOLD = 8.0
# a key re-learns a joint's relation to the landmarks where it lies within RELEARN_GATE torso
# lengths of the landmarks' place for it (the artist's own convention for the joint); a key
# further off corrects the model's error on that frame, which the carried correction holds
RELEARN_GATE = 0.2
# the joints whose relation a key re-learns: those the artist places by convention (the head,
# neck, chest and pelvis have no landmark; mocap shoulders and hips sit elsewhere than the
# model's). An elbow, wrist, knee or ankle is its landmark's own point: a key there corrects
# the model's error on that frame alone
RELEARNED = frozenset(JOINT_INDEX[n] for n in ("head_top", "neck", "chest", "pelvis",
                                              "shoulder_l", "shoulder_r", "hip_l", "hip_r"))


def hold_weight(frames):
    """The share (float in (0, 1]) of a key's correction still carried ``frames`` (>= 0)
    frames from it: exp(-frames / KEY_HOLD)."""
    return float(np.exp(-frames / KEY_HOLD))


@dataclass
class PartModel:
    """One part's block: its colour model, frame-one length and width (px), width ratio, whether
    the width follows the length, the typical D of its reliable matches."""
    model: BlockModel
    length: float
    width: float
    width_ratio: float
    follows_length: bool
    typical_d: float = None


class FusedRun:
    """A fused tracking job (``core.tracks.fusion``); the protocol of ``core.tracks.tracker.TrackingRun``.

    source: VideoSource; markers: Markers of frame ``first``; first, last: 1-based inclusive
    range (default: the marked frame to the clip's end); keyframes: {frame: {joint: (x, y)}};
    model: a ``core.tracks.landmarks.LandmarkModel``; model_stride: the model runs on every
    model_stride-th frame (1: every frame; 2: every other frame, a frame between fused with the
    model's answers on the frames either side of it, for about half the model's time, which is
    most of a frame's).
    ``steps()`` yields (done, total) per frame; ``result()`` returns Tracks of the frames done.
    """

    def __init__(self, source, markers, *, model, first=None, last=None, keyframes=None,
                 model_stride=1):
        if model_stride not in (1, 2):
            raise VidmocapError(f"model_stride {model_stride!r}: expected 1 or 2")
        self.source = source
        self.model = model
        self.model_stride = model_stride
        self.first, self.last, self.keyframes, self.markers_xy = run_inputs(
            source, markers, first=first, last=last, keyframes=keyframes)
        self._limit = np.array(source.size, np.float64) - 0.5
        self.frames, self.xy, self.confidence, self.keyed = [], [], [], []
        self.presence, self.xyz = [], []
        self.model_runs = 0
        self.started = False
        self.backward = False   # a copy tracking backwards from a key (``_track_back``)
        # the last KEY_SPREAD frames, kept only while a key lies ahead within that many
        self.recent = deque(maxlen=KEY_SPREAD)
        self._key_frames = sorted(self.keyframes)

    @property
    def total(self):
        return self.last - self.first + 1

    # -- frame one ---------------------------------------------------------------------------

    def _start(self, image):
        xy = self.markers_xy
        self.torso0 = torso_of(xy)
        pph = pixels_per_height(xy)
        work, offset = working_image(image, xy, None, PRESMOOTH_SIGMA)
        self.longest = np.zeros(len(JOINTS))
        self.parts = {}
        for part in PARTS:
            a, t = JOINT_INDEX[part.anchor], JOINT_INDEX[part.tip]
            marked = max(float(np.hypot(*(xy[t] - xy[a]))), 1.0)
            anatomical = pph * anatomical_length(part.anchor, part.tip)
            self.longest[t] = max(marked, anatomical)
            if part.anchor == "head_top":
                continue  # head_top is the root: no block of its own, the neck hangs from it
            length = max(marked, anatomical) if part.width_follows_length else anatomical
            width = part.width_ratio * (marked if part.width_follows_length else anatomical)
            rows = int(np.clip(round((1.0 + part.extension) * length / SAMPLE_SPACING_PX), 6,
                               MAX_ROWS))
            cols = int(np.clip(round(width / SAMPLE_SPACING_PX), 3, MAX_COLS))
            shape = BlockShape(rows=rows, cols=cols, extension=part.extension,
                               centre_weight=part.centre_weight, margin_weight=part.margin_weight)
            theta = float(np.arctan2(*(xy[t] - xy[a])[::-1]))
            template = sample_block(work, xy[a] - offset, theta, marked, width, shape)
            self.parts[t] = PartModel(BlockModel(shape, template, anchor_share=0.5,
                                                 zero_mean_share=0.3),
                                      length=marked, width=width, width_ratio=part.width_ratio,
                                      follows_length=part.width_follows_length)
        # the chest's bone from the pelvis
        self.longest[JOINT_INDEX["chest"]] = max(
            float(np.hypot(*(xy[steps.CHEST] - xy[steps.PELVIS]))),
            pph * anatomical_length("pelvis", "chest"))
        self.scale0 = steps.body_scale(xy, self.longest)
        self.scale = 1.0
        q, r = (KALMAN_Q * self.torso0) ** 2, (KALMAN_R * self.torso0) ** 2
        self.r0 = r
        self.kalmans = [ConstantAccelerationKalman(p, q=q, r=r, p0=r) for p in xy]
        self.definitions = JointDefinitions()
        self.prev = FrameState(self.first, xy.copy(), xy=xy.copy(), conf=np.ones(len(JOINTS)))
        self.lost = 0
        self.held = xy.copy()   # each joint where it was last held with confidence
        # each joint's correction carried from its last key (px) and that key's frame
        self.carry = np.zeros((len(JOINTS), 2))
        self.carry_frame = np.full(len(JOINTS), -1, np.int64)
        self.good_crop = steps.crop_for(xy)   # the crop the last taken landmarks imply
        self.good_frame = self.first          # and its frame
        self.look = identity.Look(identity.region_colours(image, xy))
        self.coast_from = None   # the first frame of the hidden run the joints coast through
        lm = self._first_answer(image, xy)
        presence, xyz = np.nan, None
        if lm is not None:
            # the labelling nearest the markers (the definitions still place each joint at its
            # landmarks), then the definitions learned under it, and the chain started there
            raw = lm
            nearest = sides.SideChain(steps.landmark_candidates(raw, self.definitions), xy,
                                      self.torso0)
            lm = steps.relabel(raw, sides.permutation(nearest.flips()))
            self.definitions.learn(lm.xy, xy)
            presence, xyz = lm.pose_presence, steps.model_xyz(lm)
            self.chain = sides.SideChain(steps.landmark_candidates(raw, self.definitions), xy,
                                         self.torso0)
        self.prev.landmarks = lm
        keyed = np.zeros(len(JOINTS), bool)
        keyed[list(self.keyframes.get(self.first, {}))] = True
        self._append(self.first, xy.copy(), np.ones(len(JOINTS)), keyed, presence, xyz)
        self.started = True

    def _first_answer(self, image, xy):
        """The model's answer on frame one (``FIRST_READS``) against the markers xy (16, 2), or
        None where the model gave none."""
        best, best_fit, crop = None, np.inf, self.good_crop
        for k in range(FIRST_READS):
            lm = self._run_model(image, crop)
            if lm is None:
                break
            fit = steps.marker_fit(lm, xy) + (0.0 if k == 0 else FIRST_MARGIN)
            if fit < best_fit:
                best, best_fit = lm, fit
            crop = crop_from_alignment(lm.xy[ALIGN_CENTRE], lm.xy[ALIGN_EXTENT])
        return best

    def _run_model(self, image, crop):
        self.model_runs += 1
        return self.model.run(image, crop)

    # -- one frame ---------------------------------------------------------------------------

    def _appearance(self, work, offset):
        """callable(joints (16, 2), group) -> the mean relative D of the group's limb blocks
        placed on the joints (``sides.SideChain.propose``)."""
        def relative_d(joints, group):
            ds = []
            for j in group:
                part = self.parts.get(j)
                if part is None or part.typical_d is None:
                    continue
                a = ANCHOR[j]
                d = joints[j] - joints[a]
                length = max(float(np.hypot(*d)), 1e-3)
                width = part.width_ratio * length if part.follows_length else part.width
                sample = sample_block(work, joints[a] - offset, float(np.arctan2(d[1], d[0])),
                                      length, width, part.model.shape)
                ds.append(part.model.difference(sample[None])[0] / part.typical_d)
            return float(np.mean(ds)) if ds else 0.0
        return relative_d

    def _work(self, image, pred, prev):
        """The working image (float32, pre-smoothed) around the last frame's joints and the
        prediction pred (16, 2), and its top-left corner in the frame."""
        return working_image(image, np.vstack([prev.xy, pred]), None, PRESMOOTH_SIGMA)

    def _read(self, number, image, pred, prev, work, offset):
        """Crop around the prediction pred (16, 2), run the model, choose the sides and take or
        refuse the answer as a whole (the body gate); ``prev``: the last fused frame's state;
        work, offset: ``_work`` of this frame for pred. Updates the run's lost count, crop and
        side chain. Returns a ``steps.Reading``."""
        torso = torso_of(prev.xy)
        # frames since the last good crop (a copy tracking backwards counts them backwards)
        since = abs(number - self.good_frame)
        crop = steps.crop_near(0.5 * (pred + prev.xy), self.good_crop, self.held, self.lost,
                               since)
        lm = self._run_model(image, crop)
        if self.lost > 0:
            # while lost, the crop the prediction implies is tried too: the track often still
            # holds the body where the model's presence dipped, and the grown crop around
            # where it was last held shows the body too small or not at all
            near = steps.crop_near(0.5 * (pred + prev.xy), self.good_crop, self.held, 0, since)
            answers = [lm, self._run_model(image, near)]
            looks = [self._look(image, a) for a in answers]
            if min(d for d, _colours in looks) > LOOK_GATE:
                # both on someone else (or nobody): the person may have walked on behind them;
                # crops beside the prediction's, a torso length either way, are tried too
                u, _v = near.axes()
                for sign in (-1.0, 1.0):
                    centre = np.array(near.centre) + sign * SEARCH_SHIFT * torso * u
                    answers.append(self._run_model(image, steps.Crop(tuple(centre), near.side,
                                                                       near.theta)))
                    looks.append(self._look(image, answers[-1]))
            # the answer on the marked person first, then the surer one
            best = max(range(len(answers)),
                       key=lambda i: (looks[i][0] <= LOOK_GATE, answers[i].pose_presence))
            lm = answers[best]
        # the presence is recorded whether or not the answer is taken
        reading = steps.Reading(presence=lm.pose_presence)
        fixed = self.keyframes.get(number, {})
        correction = self._correction(number)
        candidates = steps.landmark_candidates(lm, self.definitions, correction)
        flips, proposal = self.chain.propose(candidates, torso_of(pred), fixed or None,
                                             self._appearance(work, offset))
        # the chain's best path may say the track kept the mirrored labelling of a group
        swapped = self.chain.swaps(proposal)
        if swapped.any():
            self._swap_groups(swapped, pred, prev)
        lm = steps.relabel(lm, sides.permutation(flips))
        cue, rel = candidates[flips].copy(), steps.landmark_reliability(lm)
        if correction is not None:
            # where the model's own answer lies nearer the prediction than the corrected one,
            # the model has come back: the key's correction is dropped
            raw = cue - correction
            recovered = ((np.hypot(*(raw - pred).T) < np.hypot(*(cue - pred).T))
                         & self._carried())
            if recovered.any():
                cue[recovered] = raw[recovered]
                self.carry_frame[recovered] = -1
        limbs = [JOINT_INDEX[n] for n in steps.LIMB_LANDMARK]
        far = min(np.median(np.hypot(*(cue[limbs] - pred[limbs]).T)),
                  np.median(np.hypot(*(cue[limbs] - self.held[limbs]).T))) / torso
        # a lost body is looked for ever wider around where it was last held
        present = lm.pose_presence >= PRESENT
        near = present and far <= steps.BODY_GATE * (1.0 + self.lost)
        distance, colours = self._look(image, lm)
        looks_theirs = distance <= LOOK_GATE
        # hidden for long, an answer where the coasting body is: the person's look itself has
        # changed (a turn showing another side of the clothes, the light), not someone in front
        changed = (self.coast_from is not None and number - self.coast_from >= LOOK_PATIENCE
                   and present and far <= steps.BODY_GATE)
        if changed:
            self.look.relearn(colours)
        elif near and looks_theirs:
            self.look.adapt(colours, distance)
        if changed or (near and looks_theirs):
            reading.landmarks, reading.cue_l, reading.rel_l = lm, cue, rel
            reading.xyz = steps.model_xyz(lm)
            # the crop the landmarks' own body implies, for the next frames
            self.good_crop, self.good_frame = steps.crop_for(cue), number
            reading.refound = self.lost > 0
            self.lost = 0
            relabel = self.chain.commit(proposal, number - self.first, fixed or None)
            if not self.backward:   # a copy tracking backwards keeps no rows of its own
                for first, last, g in relabel:
                    self._relabel_rows(first, last, g)
        else:
            self.lost += 1
            if swapped.any():
                self._swap_groups(swapped, pred, prev)   # undone: the answer was refused
            # an answer where the person should be, on someone else: the person is hidden
            reading.hidden = self.coast_from is not None or (near and not looks_theirs)
        return reading

    def _look(self, image, lm):
        """The look's distance (dE) of the model's answer lm on image, and its region colours
        (``identity``). Left and right are pooled, so the answer's labelling moves it only
        through where the definitions place the trunk joints."""
        colours = identity.region_colours(image, self.definitions.apply(lm.xy))
        return self.look.distance(colours), colours

    def _coast(self, state, fixed, presence):
        """A frame on which the person is hidden (``LOOK_GATE``): on the first, every filter
        restarts at the last frame's joints with the trunk's median velocity over COAST_HISTORY
        frames before the last COAST_SKIP (those may already have been pulled towards the one
        in front); the joints are the filters' prediction, at COAST_CONF, the keyed ones at
        their keys. Neither the blocks nor the look adapt."""
        # hidden is lost: the model runs on every frame, its crop and gate widen
        self.lost = max(self.lost, 1)
        if self.coast_from is None:
            self.coast_from = state.number
            last = len(self.xy) - COAST_SKIP
            rows = [r[TRUNK].mean(axis=0) for r in self.xy[max(last - COAST_HISTORY - 1, 0):last]]
            if len(rows) > 1:
                v = np.median(np.diff(rows, axis=0), axis=0)
            else:
                # too few frames of its own (a run tracking back from a key): the filters' velocity
                v = np.mean([self.kalmans[j].x[2:4] for j in TRUNK], axis=0)
            for j, k in enumerate(self.kalmans):
                k.reset(self.prev.xy[j])
                k.x[2:4] = v
            state.pred[:] = steps.predict(self.kalmans)
        xy = state.xy
        xy[:] = np.clip(state.pred, -0.5, self._limit)
        state.conf[:] = COAST_CONF
        for j, p in fixed.items():
            xy[j], state.conf[j], state.keyed[j] = p, 1.0, True
            self.kalmans[j].reset(p, keep_velocity=True)
        self._append(state.number, xy.copy(), state.conf.copy(), state.keyed.copy(), presence,
                     None)
        self.prev = state

    def _end_coast(self, number):
        """The person found again on frame ``number`` after a hidden run: its frames are
        interpolated between the frame before it and this one (x_t = (1 - w) x_a + w x_b,
        w = (t - a) / (b - a)), keys kept."""
        first, self.coast_from = self.coast_from, None
        if self.backward:
            return
        a, b = first - self.first - 1, number - self.first
        if a < 0:
            return
        for row in range(a + 1, b):
            w = (row - a) / (b - a)
            free = ~self.keyed[row]
            self.xy[row][free] = ((1.0 - w) * self.xy[a] + w * self.xy[b])[free]

    def _swap_groups(self, groups, pred, prev):
        """Swap the left and right joints of the side groups ``groups`` (n_groups,) bool in the
        track's state (filters, prediction pred, the last frame prev, held places, carried
        corrections): the side chain found the track on the mirrored labelling."""
        for g in np.flatnonzero(groups):
            for a, b in sides.side_pairs(g):
                for arr in (pred, prev.xy, prev.cue_l, self.held, self.carry, self.carry_frame):
                    arr[[a, b]] = arr[[b, a]]
                self.kalmans[a], self.kalmans[b] = self.kalmans[b], self.kalmans[a]

    def _relabel_rows(self, first, last, g):
        """Swap the left and right joints of side group g in the stored rows first..last."""
        for row in range(max(first, 1), last + 1):
            for arr in (self.xy[row], self.confidence[row], self.keyed[row], self.xyz[row]):
                for a, b in sides.side_pairs(g):
                    arr[[a, b]] = arr[[b, a]]

    def _track(self, number, image, reading=None):
        """Fuse one frame: predict, the model's Reading (run here unless given: a frame the
        model skipped, or the frame after it, read ahead), the blocks, fuse, update."""
        prev = self.prev
        state = FrameState(number, steps.predict(self.kalmans))
        pred = state.pred
        # the block region: the same points (a side swap in _read only reorders them)
        work, offset = self._work(image, pred, prev)
        if reading is None:
            reading = self._read(number, image, pred, prev, work, offset)
        fixed = self.keyframes.get(number, {})
        if reading.hidden:
            self._coast(state, fixed, reading.presence)
            return
        torso = torso_of(prev.xy)
        motion = np.hypot(*(pred - prev.xy).T)
        presence = reading.presence
        if reading.cue_l is not None:
            state.landmarks = reading.landmarks
            state.cue_l, state.rel_l = reading.cue_l, reading.rel_l
        refound = reading.refound
        if refound:
            # re-found: the gates open around the model's answer
            motion = np.maximum(motion, np.hypot(*(state.cue_l - pred).T))
        xy = state.xy
        for stage in FUSE_STAGES:
            # the blocks search from the prediction (carried by the fused parent), so they are
            # a cue of their own, not the landmark's echo
            starts = np.full((len(JOINTS), 2), np.nan)
            for j in stage:
                a = ANCHOR.get(j)
                starts[j] = pred[j] if a is None else xy[a] + (pred[j] - pred[a])
            found = steps.measure_stage(self.parts, work, offset, xy, starts,
                                        [j for j in stage if j not in fixed], self.scale)
            for j in stage:
                if j in fixed:
                    # the key overrides both cues
                    xy[j], state.conf[j], state.keyed[j] = fixed[j], 1.0, True
                    continue
                if j in found:
                    tip, d = found[j]
                    part = self.parts[j]
                    typical = part.typical_d if part.typical_d is not None else d
                    state.cue_b[j] = tip
                    state.d_b[j] = d
                    state.rel_b[j] = float(np.clip(typical / max(d, 1e-6), 0.0, 1.0))
                if j == steps.CHEST and not np.all(np.isfinite(state.cue_l[j])):
                    # no landmark: the chest keeps its place on the trunk
                    xy[j] = xy[steps.PELVIS] + (prev.xy[j] - prev.xy[steps.PELVIS])
                    state.conf[j] = state.conf[steps.PELVIS]
                    continue
                xy[j], state.conf[j] = steps.fuse_joint(
                    pred[j], state.cue_l[j], state.rel_l[j], state.cue_b[j], state.rel_b[j],
                    torso, motion[j])
                if steps.check_bone(xy, j, self.longest[j], self.scale):
                    state.conf[j] *= 0.5
                xy[j] = np.clip(xy[j], -0.5, self._limit)
        if fixed:
            self._take_key(state, fixed)
        if refound:
            # the filters restart where the person was found again (no velocity from the gap)
            for j, k in enumerate(self.kalmans):
                k.reset(xy[j])
        steps.update(self.kalmans, state, self.r0)
        held = state.conf >= 0.5
        self.held[held] = xy[held]
        self._typicals(state)
        steps.adapt_blocks(self.parts, work, offset, state, ADAPT_RATE)
        s = steps.body_scale(xy, self.longest) / self.scale0
        self.scale = float(np.clip(s, self.scale * 0.97, self.scale * 1.03))
        self._append(number, xy.copy(), state.conf.copy(), state.keyed.copy(), presence,
                     reading.xyz)
        self.prev = state
        if self.coast_from is not None and reading.cue_l is not None:
            self._end_coast(number)
        if fixed and not self.backward:
            self._track_back(state, list(fixed))

    def _track_back(self, state, keyed):
        """A key reaches back: the frames before it (up to KEY_SPREAD, not past an earlier key)
        are tracked again backwards from the key's frame, by a copy of this run started there
        (its filters' velocities turned round), and each keyed joint's track there is blended
        from the forward one (weight 1 at the frame the run left from) to the backward one
        (weight 1 at the key): w_d = 1 - d / (span + 1) for the frame d before the key."""
        frames = []
        for number, image in reversed(self.recent):
            row = number - self.first
            if row <= 0 or self.keyed[row].any():
                break
            frames.append((number, image))
        if not frames:
            return
        back = copy.copy(self)
        back.backward = True
        back.keyframes = {}
        back.kalmans = copy.deepcopy(self.kalmans)
        for k in back.kalmans:
            k.x[2:4] *= -1.0   # velocity turned round; acceleration keeps its sign
        back.parts = copy.deepcopy(self.parts)
        back.definitions = copy.deepcopy(self.definitions)
        back.prev = copy.deepcopy(state)
        back.held = self.held.copy()
        back.chain = copy.deepcopy(self.chain)
        back.look = copy.copy(self.look)
        back.coast_from = None
        back.carry, back.carry_frame = self.carry.copy(), self.carry_frame.copy()
        back.frames, back.xy, back.confidence, back.keyed = [], [], [], []
        back.presence, back.xyz = [], []
        back.model_runs = 0
        for number, image in frames:
            back._track(number, image)
        self.model_runs += back.model_runs
        span = len(frames)
        for d, (number, _image) in enumerate(frames, start=1):
            row = number - self.first
            w = 1.0 - d / (span + 1.0)
            self.xy[row][keyed] = ((1.0 - w) * self.xy[row][keyed]
                                   + w * back.xy[d - 1][keyed])

    def _carried(self):
        """(16,) bool: the joints carrying a key's correction."""
        return self.carry_frame >= 0

    def _correction(self, number):
        """(16, 2) px: each joint's key correction carried to frame ``number`` (its residual at
        the key times ``hold_weight`` of the frames since), or None when no joint carries one."""
        carried = self._carried()
        if not carried.any():
            return None
        w = np.zeros(len(JOINTS))
        w[carried] = [hold_weight(abs(number - f)) for f in self.carry_frame[carried]]
        return self.carry * w[:, None]

    def _typicals(self, state):
        """Each part's typical D: the first match's, then a running mean of the confident
        matches (each capped at twice the typical, so a bad frame moves it little)."""
        for j, part in self.parts.items():
            d = state.d_b[j]
            if not np.isfinite(d):
                continue
            if part.typical_d is None:
                part.typical_d = max(d, 1e-3)
            elif state.conf[j] >= 0.6:
                part.typical_d = 0.9 * part.typical_d + 0.1 * min(d, 2.0 * part.typical_d)

    def _take_key(self, state, fixed):
        """A keyframe: its joints have overridden both cues. Each keyed joint of RELEARNED has
        its relation to the landmarks learned again from it where the key lies within
        RELEARN_GATE of the landmarks' place for it; what is left of each keyed joint's
        correction (the key minus the landmarks' place under the relations now held) is carried
        on (``_correction``); the frame's landmark cue of a keyed joint becomes its key."""
        lm = state.landmarks
        if lm is None:
            return
        keyed = list(fixed)
        torso = torso_of(state.xy)
        placed = self.definitions.apply(lm.xy)   # the landmarks' own place, no correction
        near = [j for j in keyed if j in RELEARNED
                and np.hypot(*(placed[j] - state.xy[j])) <= RELEARN_GATE * torso]
        if near:
            self.definitions.learn(lm.xy, state.xy, near)
        placed = self.definitions.apply(lm.xy)
        for j in keyed:
            self.carry[j] = state.xy[j] - placed[j]
            self.carry_frame[j] = state.number
        # the frame's landmark cue as the next frames see it (the model's continuity, a
        # skipped frame's halfway cue): the keyed joints where the key put them
        state.cue_l[keyed] = state.xy[keyed]

    def _append(self, number, xy, conf, keyed, presence, xyz):
        self.frames.append(number)
        self.xy.append(xy)
        self.confidence.append(conf)
        self.keyed.append(keyed)
        self.presence.append(presence)
        self.xyz.append(np.full((len(JOINTS), 3), np.nan) if xyz is None else xyz)

    # -- public ------------------------------------------------------------------------------

    def _skips(self, number):
        """Whether the model skips frame ``number`` (with ``model_stride`` 2, every other
        frame): never on a key, on the clip's last frame, or while the person is lost or
        hidden."""
        return (self.model_stride > 1 and not self.backward and number < self.last
                and number not in self.keyframes
                and self.lost == 0 and self.coast_from is None
                and self.prev.landmarks is not None
                and (number - self.first) % self.model_stride != 0)

    def _keep_recent(self, number, image):
        """Keep the frames a key ahead may track again backwards (``_track_back``)."""
        if any(0 < f - number <= KEY_SPREAD for f in self._key_frames):
            self.recent.append((number, image))
        else:
            self.recent.clear()

    def steps(self):
        """Track frame after frame; yields (done, total) after each frame read (a frame the
        model skips is fused with the next one)."""
        skipped = None
        for number, image in self.source.frames(self.first, self.last):
            if not self.started:
                self._start(image)
            elif skipped is None and self._skips(number):
                skipped = (number, image)
                yield len(self.frames), self.total
                continue
            elif skipped is not None:
                # the next frame is read ahead (its crop from the prediction two frames on),
                # so the skipped frame gets the model's answers on both sides of it
                ahead = copy.deepcopy(self.kalmans)
                steps.predict(ahead)
                pred = steps.predict(ahead)
                after = self._read(number, image, pred, self.prev,
                                   *self._work(image, pred, self.prev))
                if after.hidden:
                    # someone else in front on the frame read ahead: the skipped frame is read
                    # itself (it may already be hidden)
                    self._track(*skipped)
                else:
                    if after.landmarks is None:
                        self.lost += 1   # the skipped frame had no answer either
                    self._track(*skipped, reading=steps.halfway(self.prev, self.presence[-1],
                                                                self.xyz[-1], after))
                self._keep_recent(*skipped)
                skipped = None
                self._track(number, image, reading=after)
            else:
                self._track(number, image)
            self._keep_recent(number, image)
            yield len(self.frames), self.total

    def result(self):
        """Tracks of every frame finished so far: runs of low-confidence frames interpolated
        (section 3.2), then every joint smoothed over the frames (``smoothing``: the Kalman
        model run forwards and backwards, the keys and the markers held); model_presence and
        model_xyz filled."""
        if not self.frames:
            raise VidmocapError("no frame has been tracked yet")
        confidence, keyed = np.array(self.confidence), np.array(self.keyed)
        xy = interpolate_unreliable(np.array(self.xy), confidence, keyed, INTERPOLATE_BELOW,
                                    MAX_GAP)
        xy, _steps, _noises = smooth_tracks(xy, confidence, keyed, self.torso0)
        return Tracks(image_size=tuple(self.source.size), fps=float(self.source.fps),
                      frames=np.array(self.frames, np.int64), xy=xy, confidence=confidence,
                      model_presence=np.array(self.presence, np.float64),
                      model_xyz=np.array(self.xyz, np.float64), point_error=POINT_ERROR)
