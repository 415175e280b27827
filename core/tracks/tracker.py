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
``interpolate_below`` between held ones are linearly interpolated (section 3.2).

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

import numpy as np

from ..errors import VidmocapError
from ..io.formats import Tracks
from .kalman import ConstantAccelerationKalman
from .limb_fold import fold_hinge
from .morph_block import (BlockModel, BlockShape, sample_block, search_free_block,
                          search_middle_joint)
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
from .options import TrackerOptions

HEAD_TOP = JOINT_INDEX["head_top"]
NECK = JOINT_INDEX["neck"]
CHEST = JOINT_INDEX["chest"]
PELVIS = JOINT_INDEX["pelvis"]
MIDDLE_JOINTS = tuple(JOINT_INDEX[n] for n in ("elbow_l", "elbow_r", "knee_l", "knee_r"))


class _PartState:
    """Tracking state of one part: its Kalman filter, colour model and running statistics."""

    def __init__(self, part, length_px, width_px, model, kalman):
        self.part = part
        self.tip = JOINT_INDEX[part.tip]
        self.anchor = JOINT_INDEX[part.anchor]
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
                  model_xyz=None if model_xyz is None else np.round(model_xyz, 4))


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
        o = self.options
        rows = int(np.clip(round((1.0 + part.extension) * length_px / o.sample_spacing_px), 6,
                           o.max_rows))
        cols = int(np.clip(round(width_px / o.sample_spacing_px), 3, o.max_cols))
        return BlockShape(rows=rows, cols=cols, extension=part.extension,
                          centre_weight=part.centre_weight, margin_weight=part.margin_weight)

    def _start(self, image):
        o = self.options
        xy = self.markers_xy
        self.px_per_height = pixels_per_height(xy)
        self.foreground = None
        if o.foreground_weight > 0:
            self.foreground = marked_foreground(image, xy, self.px_per_height,
                                                o.presmooth_sigma)
        work, offset = self._working_image(image, xy)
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
            model = BlockModel(shape, template, anchor_share=o.anchor_share,
                               zero_mean_share=o.zero_mean_share,
                               foreground_weight=o.foreground_weight)
            start = xy[anchor] if part.anchor == "head_top" else xy[tip] - xy[anchor]
            kalman = ConstantAccelerationKalman(start, q=o.kalman_q, r=o.kalman_r, p0=o.kalman_r)
            state = _PartState(part, length, width, model, kalman)
            state.prev_length, state.prev_theta = max(marked, 1.0), theta
            state.marked_length = max(marked, 1.0)
            self.parts.append(state)
        self.borrowed = borrow_foreshortened_shins(self.parts, o.borrow_shin_below)
        keyed = np.zeros(len(JOINTS), bool)
        keyed[list(self.keyframes.get(self.first, {}))] = True
        self._append(self.first, xy.copy(), np.ones(len(JOINTS)), np.ones(len(JOINTS)), keyed)

    def _working_image(self, image, xy):
        """The search's image around the body at xy and its offset (core.tracks.image)."""
        return working_image(image, xy, self.foreground, self.options.presmooth_sigma)

    # -- one frame ---------------------------------------------------------------------------

    def _prior(self, state, pred, length_scale, typical, limit=None):
        """Extra cost of candidates: distance to the prediction, change of length, limits, and
        ``limit(points (K, 2)) -> (K,)`` (``_limit_cost``: a shin folding onto its thigh, a
        shoulder or hip off its height along the trunk)."""
        o = self.options
        part = state.part
        lo = part.min_length * state.length_px * length_scale
        hi = part.max_length * state.length_px * length_scale
        norm = state.length_px * length_scale

        reference = state.marked_length * length_scale
        prev_length = state.prev_length
        # cost = typical (w_p |P - P_pred|^2 / L^2 + k (w_l (m - m_prev)^2 / L^2
        #                 + w_r log(m / m_ref)^2)),  L = the part's length, k its length_prior
        c_pred = typical * o.prediction_weight / norm ** 2
        c_len = typical * part.length_prior * o.length_weight / norm ** 2
        c_ref = typical * part.length_prior * o.reference_length_weight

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

    def _measure(self, work, offset, predictions, scale, fixed, flow_offsets=None):
        """Track one frame top to bottom; no state changes. Returns positions (16, 2) in frame
        pixels, D (16,) of each part's match at its tip joint (nan for the placed head_top and
        chest), each part's block geometry {tip: (theta, m, n)}, and the gap (16,) between each
        match and its flow measurement in part lengths (nan without one). flow_offsets: None,
        or {tip: (2,) pixels} the flow-measured tip offsets from the anchors
        (``_flow_offsets``)."""
        o = self.options
        pos = np.full((len(JOINTS), 2), np.nan)
        dvals = np.full(len(JOINTS), np.nan)
        gaps = np.full(len(JOINTS), np.nan)
        blocks = {}
        priors = {}
        for stage in STAGES:
            # the parts of a stage hang from joints already found: their searches are set
            # up, run together (sibling_search), then finished one by one
            planned, searches = [], []
            for state, pred in ((self.parts[i], predictions[i]) for i in stage):
                part = state.part
                typical = state.typical(15.0)
                step = max(1.0, o.step_ratio * state.length_px * scale)
                radius = o.search_scale * part.search_ratio * state.length_px * scale
                max_rings = int(np.ceil(radius / step))
                width = (None if part.width_follows_length else state.width_px * scale)
                walk = dict(step=step, max_rings=max_rings, min_rings=o.min_rings,
                            final_step=o.final_step_px, refine_rings=o.refine_rings)
                if state.anchor == HEAD_TOP and HEAD_TOP not in fixed:
                    prior = self._prior(state, pred - offset, scale, typical)
                    result = search_free_block(
                        work, state.model, anchor=pred - offset, theta=state.prev_theta,
                        length=state.prev_length, width_per_length=part.width_ratio,
                        extra_cost=prior, **walk)
                    planned.append((state, step, max_rings, width, prior, result))
                    continue
                anchor = (fixed[HEAD_TOP] if state.anchor == HEAD_TOP else pos[state.anchor])
                if state.anchor == HEAD_TOP:
                    pos[HEAD_TOP] = anchor
                    tip_pred = anchor + state.prev_length * unit(state.prev_theta)
                else:
                    tip_pred = anchor + pred
                if state.tip in (JOINT_INDEX["shoulder_l"], JOINT_INDEX["shoulder_r"],
                                 JOINT_INDEX["hip_l"], JOINT_INDEX["hip_r"]):
                    tip_pred = from_trunk(self._local_prev[state.tip],
                                          trunk_frame(pos[NECK], pos[PELVIS]))
                tip_pred = self._clamp_length(state, anchor, tip_pred, scale)
                limit = self._limit_cost(state, anchor - offset, pos, offset)
                prior = self._prior(state, tip_pred - offset, scale, typical, limit)
                searches.append(AnchoredSearch(
                    state.model, anchor=anchor - offset, tip=tip_pred - offset, width=width,
                    width_per_length=part.width_ratio if width is None else None, walk=walk,
                    extra_cost=prior))
                planned.append((state, step, max_rings, width, prior, None))
            found = iter(search_anchored_blocks(work, searches))
            for state, step, max_rings, width, prior, result in planned:
                if result is not None:      # the free head block
                    theta, length = result.extra
                    pos[HEAD_TOP] = result.point + offset
                    pos[NECK] = pos[HEAD_TOP] + length * unit(theta)
                else:
                    result = next(found)
                    theta, length = result.extra
                    pos[state.tip] = result.point + offset
                prior_cost = prior(result.point[None], np.array([theta]), np.array([length]))[0]
                dvals[state.tip] = (result.cost - prior_cost if np.isfinite(result.cost)
                                    else np.inf)
                if flow_offsets is not None and state.anchor != HEAD_TOP:
                    # the second measurement of the tip: its flow-carried offset from the anchor
                    by_flow = pos[state.anchor] + flow_offsets[state.tip]
                    gaps[state.tip] = (np.hypot(*(by_flow - pos[state.tip]))
                                       / (state.length_px * scale))
                    pos[state.tip] += self.options.flow_share * (by_flow - pos[state.tip])
                pos[state.tip] = np.minimum(np.maximum(pos[state.tip], -0.5), self._limit)
                pos[HEAD_TOP] = np.minimum(np.maximum(pos[HEAD_TOP], -0.5), self._limit)
                if state.tip in fixed:
                    pos[state.tip] = fixed[state.tip]
                if state.tip == NECK and NECK in fixed:
                    pos[NECK] = fixed[NECK]
                a = pos[state.anchor]
                delta = pos[state.tip] - a
                theta = float(np.arctan2(delta[1], delta[0]))
                length = max(float(np.hypot(*delta)), 1e-3)
                w = length * state.part.width_ratio if width is None else width
                blocks[state.tip] = (theta, length, w)
                priors[state.tip] = (prior, step, max_rings, state)
                mid = state.anchor
                if (o.refine_middle_joints and mid in MIDDLE_JOINTS and mid not in fixed
                        and state.tip not in fixed):
                    self._refine_middle(work, offset, pos, blocks, priors, mid, state)
                if state.tip == PELVIS:
                    trunk = trunk_frame(pos[NECK], pos[PELVIS])
                    pos[CHEST] = fixed.get(CHEST, from_trunk(self.chest_local, trunk))
        return pos, dvals, blocks, gaps

    def _refine_middle(self, work, offset, pos, blocks, priors, mid, lower_state):
        """Re-find an elbow or knee with its upper and lower blocks together
        (``morph_block.search_middle_joint``); updates ``pos`` and ``blocks`` in place."""
        o = self.options
        prior, step, max_rings, upper_state = priors[mid]
        upper_width = blocks[mid][2]
        lower_width = blocks[lower_state.tip][2]
        result = search_middle_joint(
            work, upper_state.model, lower_state.model, anchor=pos[upper_state.anchor] - offset,
            joint=pos[mid] - offset, tip=pos[lower_state.tip] - offset, upper_width=upper_width,
            lower_width=lower_width, step=step, max_rings=max_rings, min_rings=o.min_rings,
            final_step=o.final_step_px,
                    refine_rings=o.refine_rings, extra_cost=prior)
        if not np.isfinite(result.cost):
            return
        pos[mid] = np.clip(result.point + offset, -0.5, self._limit)
        for tip, anchor, width in ((mid, upper_state.anchor, upper_width),
                                   (lower_state.tip, mid, lower_width)):
            delta = pos[tip] - pos[anchor]
            blocks[tip] = (float(np.arctan2(delta[1], delta[0])),
                           max(float(np.hypot(*delta)), 1e-3), width)

    def _flow_offsets(self, image, work, offset, prev, scale):
        """Each anchored part's tip offset from its anchor on the previous frame (prev: (16, 2)
        pixels), carried to this frame by the optical flow of the part's block: {tip: (2,)
        pixels}; None when the flow is off or has no field for this frame."""
        if self.flow is None or not self.flow.advance(image, crop_box(work, offset)):
            return None
        parts = [state for state in self.parts if state.anchor != HEAD_TOP]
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
        o = self.options
        prev = self.xy[-1]
        work, offset = self._working_image(image, prev)
        scale = self._body_scale(prev)
        prev_trunk = trunk_frame(prev[NECK], prev[PELVIS])
        self._local_prev = {j: to_trunk(prev[j], prev_trunk) for j in range(len(JOINTS))}
        predictions = self._predictions()
        flow_offsets = self._flow_offsets(image, work, offset, prev, scale)
        pos, dvals, blocks, gaps = self._measure(work, offset, predictions, scale, {},
                                                 flow_offsets)
        loss_d, loss_gaps = dvals, gaps
        keyed = np.zeros(len(JOINTS), bool)
        fixed = self.keyframes.get(number)
        if fixed:
            corrected, loss_d, blocks, loss_gaps = self._measure(
                work, offset, predictions, scale, fixed, flow_offsets)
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
            reliable = conf[j] >= o.reliable_ratio or keyed[j]
            anchor = pos[state.anchor]
            measured = anchor if state.anchor == HEAD_TOP else pos[j] - anchor
            if keyed[j] or (state.anchor == HEAD_TOP and keyed[HEAD_TOP]):
                state.kalman.reset(measured)
            else:
                state.kalman.update(measured, r=None if reliable else 100.0 * o.kalman_r)
            theta, length, width = blocks[j]
            state.prev_theta, state.prev_length = theta, length
            if keyed[j] or reliable:
                sample = sample_block(work, anchor - offset, theta, length, width,
                                      state.model.shape)
                if keyed[j]:
                    self._take_keyed_appearance(state, sample, length, miss[j],
                                                self._body_scale(pos))
                else:
                    state.model.adapt(sample, o.adapt_rate)
                    state.recent_d.append(d)
                    state.typical_d = float(statistics.median(state.recent_d))
        conf[HEAD_TOP] = conf[NECK]
        conf[CHEST] = conf[PELVIS]
        conf[keyed] = 1.0
        self._append(number, pos, conf, self.loss.update(loss_d, loss_gaps, keyed), keyed)

    def _take_keyed_appearance(self, state, sample, length, miss, keyed_scale):
        """A keyed part's block on its keyframe is authoritative.

        sample: (rows, cols, C) float32, the block on the keyframe; length: its anchor-to-tip
        length, px; miss: how far (px) the tracker's own tip was from the key; keyed_scale: the
        keyed pose's body scale. The adapted template restarts from the sample; the length
        prior's reference becomes the keyed length (over the body scale); and when the tracker
        had lost the joint (miss over ``keyframe_lost_ratio`` x the part's length) the
        frame-one template, which failed, moves ``keyframe_template_share`` of the way to the
        sample. A joint the tracker still held keeps its frame-one template (the anchor
        against drift; the keyed frame may show it partly covered).
        """
        o = self.options
        lost = miss > o.keyframe_lost_ratio * state.length_px * keyed_scale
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
        ``interpolate_below`` interpolated)."""
        if not self.frames:
            raise VidmocapError("no frame has been tracked yet")
        xy = np.array(self.xy)
        conf = np.array(self.confidence)
        if self.options.interpolate:
            xy = interpolate_unreliable(xy, np.array(self.held), np.array(self.keyed),
                                        self.options.interpolate_below, self.options.max_gap)
        return Tracks(image_size=tuple(self.source.size), fps=float(self.source.fps),
                      frames=np.array(self.frames, np.int64), xy=xy, confidence=conf)


DETECTORS = ("on", "off")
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
    """The tracking run for ``detector``: "on" the fused tracker (``core.tracks.fusion.FusedRun``),
    "off" the paper's tracker alone (``TrackingRun``, with ``options`` TrackerOptions).

    A missing or corrupt model file is bad input (VidmocapError naming the fetch command).
    Where this OpenCV cannot read the model, ``warn(message)`` (default: one line on stderr)
    says so and the paper's tracker runs instead; the run's ``notice`` holds that line (None
    otherwise). Both runs have ``steps()`` -> (done, total) per frame and ``result()``.
    """
    if detector not in DETECTORS:
        raise VidmocapError(f"detector {detector!r}: expected one of {', '.join(DETECTORS)}")
    notice = None
    if detector == "on":
        from .landmarks import ModelUnreadable
        try:
            model = _landmark_model()
        except ModelUnreadable as err:
            notice = f"{err}; tracking with the paper's tracker alone"
            (warn or _warn_stderr)(notice)
        else:
            from .fusion import FusedRun
            run = FusedRun(source, markers, model=model, first=first, last=last,
                           keyframes=keyframes)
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
    detector: "on" the fused tracker with the landmark model, "off" the paper's tracker alone
    (``make_run``). Returns Tracks.
    """
    run = make_run(source, markers, first=first, last=last, keyframes=keyframes,
                   detector=detector, options=options)
    for done, total in run.steps():
        if progress is not None:
            progress(done, total)
    return run.result()
