"""The 2D joint tracker (section 3): frame-one markers in, 16 tracked joints per frame out.

Per frame, top to bottom (head -> neck -> trunk -> limbs, ``plan.PARTS``):
1. each part's constant-acceleration Kalman filter (equations 1-2, ``kalman.py``) predicts its
   tip; the head filter runs on head_top's image position, every other filter on the tip's
   offset from its anchor joint, so a child moves with its already tracked parent;
2. the part's morph-block (equations 3-5, ``morph_block.py``) is searched along the ring path
   of figure 4 around the prediction, anchored at the tracked parent joint; the cost is
   D = 1/S plus mild priors (distance to the prediction, change of length, length limits);
3. the colour model adapts by linear weighting while the match is reliable; the first-frame
   template is kept beside the adapted one against drift;
4. beyond the paper, optical flow (``flow.py``) carries each part's previous tip offset
   to the current frame, and the block match is moved ``flow_share`` of the way towards it
   before the parts below are searched (against the block sliding on weak texture).
Reliability is the similarity S relative to the part's typical S (``confidence`` in [0, 1]):
the colour model and the Kalman filter adapt on reliable matches. Whether a joint is still
held is ``loss.LossDetector``'s (the block match against the optical flow and against
the part's early match cost, passed down the chain); runs of frames it scores below
``INTERPOLATE_BELOW`` between held ones are linearly interpolated (section 3.2).

Artist corrections (keyframes, any subset of joints on later frames) are honoured: on a
keyframe the keyed joints are fixed and their children are tracked from them, the tracker's
state restarts from there, and the difference between the corrected and the uncorrected frame
is spread linearly over the frames since the previous keyframe, so the run meets the keyframe
without a jump. A keyed part's block there is authoritative (its adapted template, its length
prior's reference, and, where the tracker had lost it, its frame-one template).

Frames are streamed from ``source.frames(first, last)``; only the joint positions are kept.

``make_run`` / ``track_clip(detector=...)`` choose between this tracker ("off") and the fused
tracker with the learned landmark model ("on", the default; ``core.tracks.fusion``).
"""

import statistics
from collections import deque
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ..errors import VidmocapError
from ..io.formats import Tracks
from .kalman import ConstantAccelerationKalman
from .limb_fold import fold_hinge
from .morph_block import BlockModel, BlockShape, sample_block, search_free_block
from .sibling_search import AnchoredSearch, search_anchored_blocks
from ..body import JOINT_INDEX, JOINTS
from .borrow import borrow_foreshortened_shins
from .flow import BodyFlow
from .image import marked_foreground, working_image
from .loss import LossDetector
from .plan import PARTS, STAGES, anatomical_length
from .trunk_rise import RiseLimit
from .geometry import (crop_box, from_trunk, interpolate_unreliable, pixels_per_height,
                             to_trunk, trunk_frame, unit)
from .inputs import run_inputs
from .options import DETECTORS, POINT_ERROR, TrackerOptions

HEAD_TOP = JOINT_INDEX["head_top"]
NECK = JOINT_INDEX["neck"]
CHEST = JOINT_INDEX["chest"]
PELVIS = JOINT_INDEX["pelvis"]
# the tips of the parts hanging from the trunk (the shoulders from the chest, the hips from the
# pelvis): predicted at their last place in the trunk's own frame (neck to pelvis), not by their
# Kalman filter, so they follow the trunk's turn and lean
CARRIED_BY_TRUNK = tuple(JOINT_INDEX[p.tip] for p in PARTS if p.anchor in ("chest", "pelvis"))

# The tracker's fixed tunables (generic; docs/tracker.md gives what was measured around them).
# the working image's Gaussian blur, px: against sensor noise; less tracked worse, more no better
PRESMOOTH_SIGMA = 1.5
# one block sample per this many px of the frame-one block: finer sampling measured no better
SAMPLE_SPACING_PX = 2.5
# caps on a block's sample grid, rows along / columns across its middle line: bound the cost
# of a candidate on a large body
MAX_ROWS, MAX_COLS = 16, 8
# the coarse ring step of figure 4's search, as a fraction of the part's anatomical length
STEP_RATIO = 0.12
# rings always walked before the paper's stopping rule applies (one ring with no better cost
# right at the prediction does not end the search)
MIN_RINGS = 2
# multiplies every part's search radius (plan.Part.search_ratio); wider searches measured no better
SEARCH_SCALE = 1.0
# the coarse-to-fine refinement halves the step down to this, px; 1 px measured worse
FINAL_STEP_PX = 0.5
# rings walked at each finer step of the refinement (one ring of the halved step spans the
# coarser step around the best point)
REFINE_RINGS = 1
# share of D against the first-frame template (the rest against the adapted one): drift anchor
ANCHOR_SHARE = 0.5
# share of D on zero-mean colours (each block's mean removed): survives lighting changes
ZERO_MEAN_SHARE = 0.3
# linear-weighting rate of the colour model on reliable frames; faster rates measured no better
ADAPT_RATE = 0.1
# prior costs (x the part's typical D): squared distance to the prediction and squared change
# of length, both over the part's length; smaller weights measured no better
PREDICTION_WEIGHT = 0.5
LENGTH_WEIGHT = 1.0
# prior cost (x typical D) of the squared log ratio of the length to the marked frame's length
# (times the body's scale): stops a joint sliding along a weakly textured limb
REFERENCE_LENGTH_WEIGHT = 2.0
# acceleration (px^2/frame^4) and measurement (px^2) noise variances Q, R of equations 1-2; a
# ten times smaller or larger Q measured worse
KALMAN_Q, KALMAN_R = 0.5, 1.0
# an unreliable match updates its Kalman filter with this many times R (trusted far less)
UNRELIABLE_R_FACTOR = 100.0
# a match is reliable (the colour model and the Kalman filter adapt to it) at S >= this x the
# part's typical S
RELIABLE_RATIO = 0.6
# D taken as the typical D of a part before it has a reliable match (colour units)
TYPICAL_D_START = 15.0
# runs of frames the loss detector scores below this are interpolated (section 3.2)
INTERPOLATE_BELOW = 0.3
# a keyed part counts as lost (its frame-one template then moves to the key's block) when the
# tracker's own tip was more than this many part lengths from the key
KEYFRAME_LOST_RATIO = 0.5


class _PartState:
    """Tracking state of one part: its Kalman filter, colour model and running statistics."""

    def __init__(self, part, length_px, width_px, model, kalman):
        self.part = part
        self.tip = JOINT_INDEX[part.tip]
        self.anchor = JOINT_INDEX[part.anchor]
        # the head block (head_top to the neck): its filter runs on head_top's image position,
        # and unless head_top is keyed its block is free (head_top searched with it)
        self.is_head = self.anchor == HEAD_TOP
        self.length_px = length_px          # anatomical length on the marked frame, px
        self.width_px = width_px            # block width on the marked frame, px
        self.model = model
        self.kalman = kalman
        self.recent_d = deque(maxlen=15)    # D of recent reliable matches
        self.typical_d = None
        self.prev_length = None
        self.prev_theta = None
        self.marked_length = None           # anchor-to-tip length on the marked frame, px

    def typical(self, fallback):
        return self.typical_d if self.typical_d is not None else fallback


class Block(NamedTuple):
    """A part's block as found on a frame: theta, the angle of its middle line (radians, image
    axes), its length m and width n (px), from the anchor joint to the tip joint."""
    theta: float
    length: float
    width: float


@dataclass
class Measurement:
    """One frame tracked top to bottom (``TrackingRun.measure``).

    xy: (16, 2) float64 frame pixels; d: (16,) float64 D of each part's match at its tip joint
    (nan for the placed head_top and chest, inf without an admissible candidate); blocks:
    {tip: Block}; flow_gap: (16,) float64 the gap between each match and its flow measurement
    in part lengths (nan without one).
    """
    xy: np.ndarray
    d: np.ndarray
    blocks: dict
    flow_gap: np.ndarray

    @classmethod
    def empty(cls):
        n = len(JOINTS)
        return cls(xy=np.full((n, 2), np.nan), d=np.full(n, np.nan), blocks={},
                   flow_gap=np.full(n, np.nan))


@dataclass
class _PlannedSearch:
    """One part's search on one frame, set up before its stage's searches run together.

    state: the part's _PartState; width: block width n (px), or None where it follows the
    length; prior: the priors' cost function (``TrackingRun._prior``), added to D in the
    search and taken off again after it; search: the AnchoredSearch of an anchored block, or
    free_head: the free head block's SearchResult (searched at once, it has no siblings).
    """
    state: object
    width: object
    prior: object
    search: object = None
    free_head: object = None


def marker_precision(xy, image_size):
    """Pixels (..., 2) float64 held at the precision of a Blender marker: its normalised
    coordinates (x + 1/2) / W and 1 - (y + 1/2) / H stored as float32, read back as pixels.

    The tracker's choices can turn on a hundred-thousandth of a pixel in the markers; the
    add-on's markers live in float32, so the command line (core run) tracks from these numbers
    and gives the add-on's tracks, and its solve.
    """
    w, h = image_size
    xy = np.asarray(xy, np.float64)
    co_x = ((xy[..., 0] + 0.5) / w).astype(np.float32).astype(np.float64)
    co_y = (1.0 - (xy[..., 1] + 0.5) / h).astype(np.float32).astype(np.float64)
    return np.stack([co_x * w - 0.5, (1.0 - co_y) * h - 0.5], axis=-1)


def stored_precision(tracks):
    """Tracks held at the precision they are stored at: the points as Blender's markers hold
    them (marker_precision), the confidences at tracks.json's and the add-on's 4 decimals. The
    solve's choices (near or far, the focal length's search) can turn on such digits; the
    command line solves these, as the add-on solves what it reads back from its markers."""
    presence, model_xyz = tracks.model_presence, tracks.model_xyz
    return Tracks(image_size=tracks.image_size, fps=tracks.fps, frames=tracks.frames.copy(),
                  xy=marker_precision(tracks.xy, tracks.image_size),
                  confidence=np.round(tracks.confidence, 4),
                  model_presence=None if presence is None else np.round(presence, 4),
                  model_xyz=None if model_xyz is None else np.round(model_xyz, 4),
                  point_error=tracks.point_error)


class TrackingRun:
    """A tracking job that can be stepped (a Blender modal operator) or run through.

    source: VideoSource (``core.io.video``); markers: Markers of frame ``first``; first, last:
    1-based inclusive frame range (default: the marked frame to the clip's end);
    keyframes: {frame: {joint: (x, y)}} artist corrections; options: TrackerOptions.
    ``steps()`` yields (done, total) once per frame processed; ``result()`` returns a Tracks
    of every frame finished so far. ``held``: per finished frame, (16,) float64 in [0, 1], the
    loss detector's score of each joint (``loss``; 1 on the marked frame and keyed
    joints); ``borrowed``: the shins that took the opposite shin's appearance on the marked
    frame (``borrow``).

    A frame's three stages are public so that a benchmark can time or replace one (a subclass
    overriding it): ``working_image`` (the crop searched), ``flow_offsets`` (the flow's
    measurements) and ``measure`` (the block searches, a Measurement).
    """

    def __init__(self, source, markers, *, first=None, last=None, keyframes=None, options=None):
        self.source = source
        self.options = options or TrackerOptions()
        self.first, self.last, self.keyframes, self.markers_xy = run_inputs(
            source, markers, first=first, last=last, keyframes=keyframes)
        self._limit = np.array(source.size, np.float64) - 0.5  # last pixel centre + 1/2
        self.frames = []
        self.xy = []
        self.confidence = []
        self.held = []
        self.keyed = []
        self._last_key_row = 0
        self.parts, self.borrowed = None, []

    @property
    def total(self):
        return self.last - self.first + 1

    # -- set-up on the marked frame ----------------------------------------------------------

    def _shape_for(self, part, length_px, width_px):
        rows = int(np.clip(round((1.0 + part.extension) * length_px / SAMPLE_SPACING_PX), 6,
                           MAX_ROWS))
        cols = int(np.clip(round(width_px / SAMPLE_SPACING_PX), 3, MAX_COLS))
        return BlockShape(rows=rows, cols=cols, extension=part.extension,
                          centre_weight=part.centre_weight, margin_weight=part.margin_weight)

    def _start(self, image):
        o = self.options
        xy = self.markers_xy
        self.px_per_height = pixels_per_height(xy)
        self.foreground = None
        if o.foreground_weight > 0:
            self.foreground = marked_foreground(image, xy, self.px_per_height,
                                                PRESMOOTH_SIGMA)
        work, offset = self.working_image(image, xy)
        self.flow = None
        if o.flow_share > 0:
            self.flow = BodyFlow(scale=o.flow_scale)
            self.flow.advance(image, crop_box(work, offset))
        self.trunk_length0 = max(float(np.hypot(*(xy[PELVIS] - xy[NECK]))), 1.0)
        self.chest_local = to_trunk(xy[CHEST], trunk_frame(xy[NECK], xy[PELVIS]))
        self.rise = RiseLimit(xy, weight=o.rise_weight, slack=o.rise_slack, scale=o.rise_scale)
        self.loss = LossDetector(
            [JOINT_INDEX[p.tip] for p in PARTS], [JOINT_INDEX[p.anchor] for p in PARTS],
            slack=o.loss_flow_slack, span=o.loss_flow_span, start_frames=o.loss_start_frames,
            level_power=o.loss_level_power, placed={HEAD_TOP: NECK, CHEST: PELVIS})
        self.parts = []
        self._parent_anchor = {JOINT_INDEX[p.tip]: JOINT_INDEX[p.anchor] for p in PARTS}
        for part in PARTS:
            anchor, tip = JOINT_INDEX[part.anchor], JOINT_INDEX[part.tip]
            marked = float(np.hypot(*(xy[tip] - xy[anchor])))
            anatomical = self.px_per_height * anatomical_length(part.anchor, part.tip)
            length = max(marked, anatomical) if part.width_follows_length else anatomical
            width = part.width_ratio * (marked if part.width_follows_length else anatomical)
            shape = self._shape_for(part, length, width)
            theta = float(np.arctan2(*(xy[tip] - xy[anchor])[::-1]))
            template = sample_block(work, xy[anchor] - offset, theta, max(marked, 1.0), width,
                                    shape)
            model = BlockModel(shape, template, anchor_share=ANCHOR_SHARE,
                               zero_mean_share=ZERO_MEAN_SHARE,
                               foreground_weight=o.foreground_weight)
            start = xy[anchor] if part.anchor == "head_top" else xy[tip] - xy[anchor]
            kalman = ConstantAccelerationKalman(start, q=KALMAN_Q, r=KALMAN_R, p0=KALMAN_R)
            state = _PartState(part, length, width, model, kalman)
            state.prev_length, state.prev_theta = max(marked, 1.0), theta
            state.marked_length = max(marked, 1.0)
            self.parts.append(state)
        self.borrowed = borrow_foreshortened_shins(self.parts, o.borrow_shin_below)
        keyed = np.zeros(len(JOINTS), bool)
        keyed[list(self.keyframes.get(self.first, {}))] = True
        self._append(self.first, xy.copy(), np.ones(len(JOINTS)), np.ones(len(JOINTS)), keyed)

    def working_image(self, image, xy):
        """The search's image around the body at xy and its offset (core.tracks.image)."""
        return working_image(image, xy, self.foreground, PRESMOOTH_SIGMA)

    # -- one frame ---------------------------------------------------------------------------

    def _prior(self, state, pred, length_scale, typical, limit=None):
        """Extra cost of candidates: distance to the prediction, change of length, limits, and
        ``limit(points (K, 2)) -> (K,)`` (``_limit_cost``: a shin folding onto its thigh, a
        shoulder or hip off its height along the trunk)."""
        part = state.part
        lo = part.min_length * state.length_px * length_scale
        hi = part.max_length * state.length_px * length_scale
        norm = state.length_px * length_scale

        reference = state.marked_length * length_scale
        prev_length = state.prev_length
        # cost = typical (w_p |P - P_pred|^2 / L^2 + k (w_l (m - m_prev)^2 / L^2
        #                 + w_r log(m / m_ref)^2)),  L = the part's length, k its length_prior
        c_pred = typical * PREDICTION_WEIGHT / norm ** 2
        c_len = typical * part.length_prior * LENGTH_WEIGHT / norm ** 2
        c_ref = typical * part.length_prior * REFERENCE_LENGTH_WEIGHT

        def cost(points, thetas, lengths):
            d = points - pred
            out = (c_pred * np.add.reduce(d * d, axis=1) + c_len * (lengths - prev_length) ** 2
                   + c_ref * np.log(np.maximum(lengths, 1e-3) / reference) ** 2)
            if np.minimum.reduce(lengths) < lo or np.maximum.reduce(lengths) > hi:
                out[(lengths < lo) | (lengths > hi)] = np.inf
            if limit is not None:
                out += typical * limit(points)
            return out
        return cost

    def _limit_cost(self, state, anchor, pos, offset):
        """Cost (x the part's typical D) of candidate tips (K, 2), crop pixels, that fold the
        block onto its parent block (``limb_fold.fold_hinge``, squared), or of a shoulder or
        hip off its height along the trunk (``trunk_rise.RiseLimit``); None without a limit.
        anchor: (2,) crop pixels; pos: (16, 2) this frame's joints."""
        weight = self.options.fold_weight
        part = state.part
        if state.tip in self.rise.marked:
            return self.rise.cost(state.tip, pos, offset)
        if weight <= 0 or part.min_fold_deg <= 0 or state.anchor not in self._parent_anchor:
            return None
        parent = pos[self._parent_anchor[state.anchor]] - offset
        cos_limit = np.cos(np.radians(part.min_fold_deg))
        return lambda points: weight * fold_hinge(points, anchor, parent, cos_limit) ** 2

    def _clamp_length(self, state, anchor, tip, scale):
        """Move a predicted tip into the part's length limits (a runaway prediction otherwise
        leaves the search with no admissible candidate)."""
        d = tip - anchor
        length = float(np.hypot(*d))
        lo = state.part.min_length * state.length_px * scale
        hi = state.part.max_length * state.length_px * scale
        if length < 1e-6:
            d, length = state.prev_length * unit(state.prev_theta), state.prev_length
        return anchor + d * (np.clip(length, lo * 1.05, hi * 0.95) / length)

    def measure(self, work, offset, predictions, scale, fixed, flow_offsets=None):
        """Track one frame top to bottom, stage by stage (``plan.STAGES``); no state changes.

        work, offset: the working image (H, W, C) float32 and its corner (2,) in frame pixels
        (``working_image``); predictions: per part (``parts``), the Kalman filter's (2,)
        prediction (the head block's head_top, every other part's tip offset from its anchor);
        scale: the body's image scale against the marked frame; fixed: {joint: (2,) px} the
        keyed joints of this frame ({} for none); flow_offsets: None, or {tip: (2,) px} the
        flow-measured tip offsets from the anchors (``flow_offsets``). Returns a Measurement.
        """
        frame = Measurement.empty()
        for stage in STAGES:
            # the parts of a stage hang from joints already found: their searches are set
            # up, run together (sibling_search), then finished one by one
            planned = [self._plan_search(work, offset, self.parts[i], predictions[i], scale,
                                         fixed, frame.xy) for i in stage]
            anchored = iter(search_anchored_blocks(
                work, [plan.search for plan in planned if plan.free_head is None]))
            for plan in planned:
                found = next(anchored) if plan.free_head is None else plan.free_head
                self._finish_search(plan, found, offset, scale, fixed, flow_offsets, frame)
        return frame

    def _plan_search(self, work, offset, state, prediction, scale, fixed, xy):
        """One part's search on this frame (``_PlannedSearch``); xy (16, 2) frame pixels holds
        the joints found so far. The free head block is searched here at once; an anchored
        block's search is returned to run with its siblings."""
        part = state.part
        typical = state.typical(TYPICAL_D_START)
        step = max(1.0, STEP_RATIO * state.length_px * scale)
        radius = SEARCH_SCALE * part.search_ratio * state.length_px * scale
        walk = dict(step=step, max_rings=int(np.ceil(radius / step)), min_rings=MIN_RINGS,
                    final_step=FINAL_STEP_PX, refine_rings=REFINE_RINGS)
        width = None if part.width_follows_length else state.width_px * scale
        if state.is_head and HEAD_TOP not in fixed:
            # the free head block: head_top is searched too, around its own prediction
            prior = self._prior(state, prediction - offset, scale, typical)
            found = search_free_block(
                work, state.model, anchor=prediction - offset, theta=state.prev_theta,
                length=state.prev_length, width_per_length=part.width_ratio, extra_cost=prior,
                **walk)
            return _PlannedSearch(state, width, prior, free_head=found)
        if state.is_head:
            # a keyed head_top anchors the head block; the neck is predicted at the end of
            # the previous frame's block from it
            anchor = fixed[HEAD_TOP]
            xy[HEAD_TOP] = anchor
            tip = anchor + state.prev_length * unit(state.prev_theta)
        else:
            anchor = xy[state.anchor]
            tip = anchor + prediction
        if state.tip in CARRIED_BY_TRUNK:
            tip = from_trunk(self._local_prev[state.tip], trunk_frame(xy[NECK], xy[PELVIS]))
        tip = self._clamp_length(state, anchor, tip, scale)
        limit = self._limit_cost(state, anchor - offset, xy, offset)
        prior = self._prior(state, tip - offset, scale, typical, limit)
        search = AnchoredSearch(
            state.model, anchor=anchor - offset, tip=tip - offset, width=width,
            width_per_length=part.width_ratio if width is None else None, walk=walk,
            extra_cost=prior)
        return _PlannedSearch(state, width, prior, search=search)

    def _finish_search(self, plan, found, offset, scale, fixed, flow_offsets, frame):
        """Write one part's search result ``found`` (SearchResult) into ``frame`` (Measurement):
        its tip (and for the free head block head_top), D, the flow gap, the block; the tip
        moved towards its flow measurement, kept on the image, replaced by a key."""
        state = plan.state
        xy, tip = frame.xy, state.tip
        theta, length = found.extra
        if plan.free_head is not None:
            # the head block's found anchor is head_top; the neck is its lower end
            xy[HEAD_TOP] = found.point + offset
            xy[NECK] = xy[HEAD_TOP] + length * unit(theta)
        else:
            xy[tip] = found.point + offset
        # D of the match alone, without the priors
        prior_cost = plan.prior(found.point[None], np.array([theta]), np.array([length]))[0]
        frame.d[tip] = found.cost - prior_cost if np.isfinite(found.cost) else np.inf
        if flow_offsets is not None and not state.is_head:
            # the second measurement of the tip: its flow-carried offset from the anchor
            by_flow = xy[state.anchor] + flow_offsets[tip]
            frame.flow_gap[tip] = np.hypot(*(by_flow - xy[tip])) / (state.length_px * scale)
            xy[tip] += self.options.flow_share * (by_flow - xy[tip])
        xy[tip] = np.minimum(np.maximum(xy[tip], -0.5), self._limit)
        if state.is_head:
            xy[HEAD_TOP] = np.minimum(np.maximum(xy[HEAD_TOP], -0.5), self._limit)
        if tip in fixed:
            xy[tip] = fixed[tip]
        delta = xy[tip] - xy[state.anchor]
        length = max(float(np.hypot(*delta)), 1e-3)
        frame.blocks[tip] = Block(theta=float(np.arctan2(delta[1], delta[0])), length=length,
                                  width=length * state.part.width_ratio if plan.width is None
                                  else plan.width)
        if tip == PELVIS:
            # the chest is placed, not searched: at its marked place in the trunk's frame
            xy[CHEST] = fixed.get(CHEST, from_trunk(self.chest_local,
                                                    trunk_frame(xy[NECK], xy[PELVIS])))

    def flow_offsets(self, image, work, offset, prev, scale):
        """Each anchored part's tip offset from its anchor on the previous frame (prev: (16, 2)
        pixels), carried to this frame by the optical flow of the part's block: {tip: (2,)
        pixels}; None when the flow is off or has no field for this frame."""
        if self.flow is None or not self.flow.advance(image, crop_box(work, offset)):
            return None
        parts = [state for state in self.parts if not state.is_head]
        anchors = np.array([prev[state.anchor] for state in parts])
        tips = np.array([prev[state.tip] for state in parts])
        widths = [state.prev_length * state.part.width_ratio if state.part.width_follows_length
                  else state.width_px * scale for state in parts]
        d_anchors, d_tips = self.flow.segment_motion(anchors, tips, widths)
        carried = (tips + d_tips) - (anchors + d_anchors)
        offsets = {state.tip: carried[i] for i, state in enumerate(parts)}
        return offsets

    def _predictions(self):
        return [state.kalman.predict() for state in self.parts]

    def _track(self, number, image):
        prev = self.xy[-1]
        work, offset = self.working_image(image, prev)
        scale = self._body_scale(prev)
        prev_trunk = trunk_frame(prev[NECK], prev[PELVIS])
        self._local_prev = {j: to_trunk(prev[j], prev_trunk) for j in range(len(JOINTS))}
        predictions = self._predictions()
        flow_offsets = self.flow_offsets(image, work, offset, prev, scale)
        own = self.measure(work, offset, predictions, scale, {}, flow_offsets)
        pos, dvals, blocks = own.xy, own.d, own.blocks
        held_by = own          # what the loss detector scores: the keyed frame's, if keyed
        keyed = np.zeros(len(JOINTS), bool)
        fixed = self.keyframes.get(number)
        if fixed:
            held_by = self.measure(work, offset, predictions, scale, fixed, flow_offsets)
            corrected, blocks = held_by.xy, held_by.blocks
            self._spread_residual(corrected - pos)
            miss = np.hypot(*(corrected - pos).T)
            pos = corrected
            keyed[list(fixed)] = True
            self.rise.rekey(pos, keyed)
        conf = np.ones(len(JOINTS))
        for state in self.parts:
            j = state.tip
            d = dvals[j]
            typical = state.typical(d)
            conf[j] = float(np.clip(typical / max(d, 1e-6), 0.0, 1.0))
            reliable = conf[j] >= RELIABLE_RATIO or keyed[j]
            anchor = pos[state.anchor]
            measured = anchor if state.is_head else pos[j] - anchor
            if keyed[j] or (state.is_head and keyed[HEAD_TOP]):
                state.kalman.reset(measured)
            else:
                state.kalman.update(measured,
                                    r=None if reliable else UNRELIABLE_R_FACTOR * KALMAN_R)
            theta, length, width = blocks[j]
            state.prev_theta, state.prev_length = theta, length
            if keyed[j] or reliable:
                sample = sample_block(work, anchor - offset, theta, length, width,
                                      state.model.shape)
                if keyed[j]:
                    self._take_keyed_appearance(state, sample, length, miss[j],
                                                self._body_scale(pos))
                else:
                    state.model.adapt(sample, ADAPT_RATE)
                    state.recent_d.append(d)
                    state.typical_d = float(statistics.median(state.recent_d))
        conf[HEAD_TOP] = conf[NECK]
        conf[CHEST] = conf[PELVIS]
        conf[keyed] = 1.0
        self._append(number, pos, conf, self.loss.update(held_by.d, held_by.flow_gap, keyed),
                     keyed)

    def _take_keyed_appearance(self, state, sample, length, miss, keyed_scale):
        """A keyed part's block on its keyframe is authoritative.

        sample: (rows, cols, C) float32, the block on the keyframe; length: its anchor-to-tip
        length, px; miss: how far (px) the tracker's own tip was from the key; keyed_scale: the
        keyed pose's body scale. The adapted template restarts from the sample; the length
        prior's reference becomes the keyed length (over the body scale); and when the tracker
        had lost the joint (miss over ``KEYFRAME_LOST_RATIO`` x the part's length) the
        frame-one template, which failed, moves ``keyframe_template_share`` of the way to the
        sample. A joint the tracker still held keeps its frame-one template (the anchor
        against drift; the keyed frame may show it partly covered).
        """
        o = self.options
        lost = miss > KEYFRAME_LOST_RATIO * state.length_px * keyed_scale
        state.model.reset_adapted(sample, first_share=o.keyframe_template_share if lost else 0.0)
        state.marked_length = max(length / keyed_scale, 1.0)

    def _body_scale(self, prev):
        """The body's image scale against the marked frame (moving to or from the camera):
        the trunk's image length over its marked length."""
        trunk = float(np.hypot(*(prev[PELVIS] - prev[NECK])))
        return max(trunk / self.trunk_length0, 0.3)

    def _spread_residual(self, residual):
        """Spread a keyframe's correction linearly over the frames since the previous keyframe:
        row r after the previous keyframe row k0 moves by residual x (r - k0) / (k - k0)."""
        k0 = self._last_key_row
        k = len(self.xy)
        for row in range(k0 + 1, k):
            self.xy[row] = self.xy[row] + residual * ((row - k0) / (k - k0))

    def _append(self, number, pos, conf, held, keyed):
        if keyed.any():
            self._last_key_row = len(self.xy)
        self.frames.append(number)
        self.xy.append(pos)
        self.confidence.append(conf)
        self.held.append(held)
        self.keyed.append(keyed)

    # -- public ------------------------------------------------------------------------------

    def steps(self):
        """Track frame after frame; yields (done, total) after each frame."""
        for number, image in self.source.frames(self.first, self.last):
            if self.parts is None:
                self._start(image)
            else:
                self._track(number, image)
            yield len(self.frames), self.total

    def result(self):
        """Tracks of every frame finished so far (short runs the loss detector scores below
        ``INTERPOLATE_BELOW`` interpolated)."""
        if not self.frames:
            raise VidmocapError("no frame has been tracked yet")
        xy = np.array(self.xy)
        conf = np.array(self.confidence)
        xy = interpolate_unreliable(xy, np.array(self.held), np.array(self.keyed),
                                    INTERPOLATE_BELOW, self.options.max_gap)
        return Tracks(image_size=tuple(self.source.size), fps=float(self.source.fps),
                      frames=np.array(self.frames, np.int64), xy=xy, confidence=conf,
                      point_error=POINT_ERROR)


_MODELS = {}


def _landmark_model():
    """The landmark model, loaded once per process (``core.tracks.landmarks``)."""
    from .landmarks import LandmarkModel, ModelUnreadable, find_model
    from .landmarks.blazepose import tflite_unsupported
    # an OpenCV that cannot read TFLite at all makes the model file moot: said before the file
    reason = tflite_unsupported()
    if reason:
        raise ModelUnreadable(reason)
    path = find_model()
    if path not in _MODELS:
        _MODELS[path] = LandmarkModel(path)
    return _MODELS[path]


def _warn_stderr(message):
    import sys
    print(f"vidmocap: warning: {message}", file=sys.stderr)


def make_run(source, markers, *, first=None, last=None, keyframes=None, detector="on",
             options=None, warn=None):
    """The tracking run for ``detector``: "on" the fused tracker (``core.tracks.fusion.FusedRun``)
    with the landmark model on every frame, "fast" the same with the model on every other frame
    (the frames between fused from the answers either side), "off" the paper's tracker alone
    (``TrackingRun``, with ``options`` TrackerOptions).

    A missing or corrupt model file is bad input (VidmocapError naming the fetch command).
    Where this OpenCV cannot read the model, ``warn(message)`` (default: one line on stderr)
    says so and the paper's tracker runs instead; the run's ``notice`` holds that line (None
    otherwise). Both runs have ``steps()`` -> (done, total) per frame and ``result()``.
    """
    if detector not in DETECTORS:
        raise VidmocapError(f"detector {detector!r}: expected one of {', '.join(DETECTORS)}")
    notice = None
    if detector in ("on", "fast"):
        from .landmarks import ModelUnreadable
        try:
            model = _landmark_model()
        except ModelUnreadable as err:
            notice = f"{err}; tracking with the paper's tracker alone"
            (warn or _warn_stderr)(notice)
        else:
            from .fusion import FusedRun
            run = FusedRun(source, markers, model=model, first=first, last=last,
                           keyframes=keyframes, model_stride=2 if detector == "fast" else 1)
            run.notice = None
            return run
    run = TrackingRun(source, markers, first=first, last=last, keyframes=keyframes,
                      options=options if isinstance(options, TrackerOptions) else None)
    run.notice = notice
    return run


def track_clip(source, markers, *, first=None, last=None, keyframes=None, options=None,
               progress=None, detector="on"):
    """Track the 16 joints from ``markers`` through frames first..last of ``source``.

    source: VideoSource; markers: Markers on frame ``first``; keyframes: {frame: {joint: (x, y)}}
    corrections; options: TrackerOptions (the paper's tracker); progress: callable(done, total);
    detector: "on" the fused tracker with the landmark model on every frame, "fast" with it on
    every other frame, "off" the paper's tracker alone (``make_run``). Returns Tracks.
    """
    run = make_run(source, markers, first=first, last=last, keyframes=keyframes,
                   detector=detector, options=options)
    for done, total in run.steps():
        if progress is not None:
            progress(done, total)
    return run.result()
