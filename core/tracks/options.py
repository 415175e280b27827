"""Tunables of the 2D joint tracker (``core.tracks.tracker``): ``TrackerOptions``.

Every field is generic (nothing is fitted to one clip by name); docs/tracker.md says what each
addition does and why, docs/history.md what the measurements behind them showed.
"""

from dataclasses import dataclass

from ..errors import VidmocapError


@dataclass
class TrackerOptions:
    """Tunables of the tracker (all generic: nothing here is fitted to one clip).

    presmooth_sigma: Gaussian blur (px) of each frame before matching (sensor noise);
    sample_spacing_px, max_rows, max_cols: sub-pixel grid of a block (one sample per
        ``sample_spacing_px`` of the frame-one block, capped);
    step_ratio: coarse ring step as a fraction of the part's anatomical length;
    min_rings: rings always walked before the stopping rule applies; final_step_px: finest step;
    refine_rings: rings walked at each finer step of the coarse-to-fine refinement;
    search_scale: multiplies every part's search radius (``plan.Part.search_ratio``);
    anchor_share: share of D measured against the first-frame template;
    foreground_weight: how much D grows (colour units) for a block wholly on background colours
        (``colour.ForegroundModel``; 0 switches the model off);
    zero_mean_share: share of D measured on zero-mean colours (lighting changes);
    adapt_rate: linear-weighting rate of the colour model on reliable frames;
    prediction_weight, length_weight: prior costs (x the part's typical D) for the squared
        distance to the prediction and the squared change of length, both over the part length;
    reference_length_weight: prior cost (x typical D) of the squared log ratio of the length to
        the marked frame's length (times the body's image scale): stops a joint sliding along
        a weakly textured limb;
    kalman_q, kalman_r: acceleration and measurement noise variances of equations 1-2;
    reliable_ratio: a match is reliable (the colour model and the Kalman filter adapt to it)
        when S >= reliable_ratio x the part's typical S;
    interpolate_below, max_gap: runs of at most ``max_gap`` frames whose loss-detector score
        (``TrackingRun.held``) is below ``interpolate_below`` are interpolated between their
        neighbours (section 3.2);
    interpolate: whether ``result()`` interpolates those runs at all;
    refine_middle_joints: re-find each elbow and knee with its upper and lower blocks together
        once the wrist / ankle below it is found;
    flow_share: how far (0..1) each anchored part's matched tip is moved towards its
        optical-flow measurement, the previous tip offset carried by the flow of the block
        (``flow.BodyFlow``) and added to the tracked anchor; 0 switches the flow off;
    flow_scale: the optical flow runs on grey frames downscaled by this factor;
    fold_weight: prior cost (x typical D) of a block folded flat onto its parent block, for
        parts with a fold limit (``plan.Part.min_fold_deg``: the shins), squared hinge
        below the limit (``limb_fold.fold_hinge``); 0 switches it off;
    rise_weight, rise_slack, rise_scale: prior cost (x typical D) of a shoulder or hip
        candidate whose height along the trunk (neck to pelvis, in trunk lengths) lies more
        than rise_slack from the marked frame's: rise_weight x (excess / rise_scale)^2
        (``trunk_rise.rise_excess``); rise_weight 0 switches it off;
    keyframe_template_share: on a keyframe, how far (0..1) the frame-one template of a keyed
        part the tracker had lost moves to the keyframe's block (its appearance there);
    keyframe_lost_ratio: a keyed part counts as lost when the tracker's own tip was more than
        this many part lengths from the key;
    loss_flow_slack, loss_flow_span: the loss detector's score (``loss.LossDetector``,
        ``TrackingRun.held``) falls from 1 to 0 as the gap between a block match and its flow
        measurement grows from slack to slack + span part lengths;
    loss_start_frames, loss_level_power: it is also multiplied by (D_start / D) ** power,
        D_start the median match cost of the part's first ``loss_start_frames`` frames;
    borrow_shin_below: a shin marked shorter than this fraction of its anatomical length (the
        body's image scale) takes the opposite shin's frame-one template and marked length
        ratio when that one is not foreshortened (``borrow``; 0: never).
    """
    presmooth_sigma: float = 1.5
    sample_spacing_px: float = 2.5
    max_rows: int = 16
    max_cols: int = 8
    step_ratio: float = 0.12
    min_rings: int = 2
    search_scale: float = 1.0
    final_step_px: float = 0.5
    refine_rings: int = 1
    foreground_weight: float = 30.0
    anchor_share: float = 0.5
    zero_mean_share: float = 0.3
    adapt_rate: float = 0.1
    prediction_weight: float = 0.5
    length_weight: float = 1.0
    reference_length_weight: float = 2.0
    kalman_q: float = 0.5
    kalman_r: float = 1.0
    reliable_ratio: float = 0.6
    interpolate_below: float = 0.3
    max_gap: int = 6
    interpolate: bool = True
    refine_middle_joints: bool = False
    flow_share: float = 0.5
    flow_scale: float = 0.5
    fold_weight: float = 2.0
    rise_weight: float = 1.0
    rise_slack: float = 0.12
    rise_scale: float = 0.05
    keyframe_template_share: float = 1.0
    keyframe_lost_ratio: float = 0.5
    loss_flow_slack: float = 0.05
    loss_flow_span: float = 0.4
    loss_start_frames: int = 5
    loss_level_power: float = 0.5
    borrow_shin_below: float = 0.5

    def __post_init__(self):
        """Raise VidmocapError for a share, scale or loss-detector setting outside its range."""
        if not 0.0 <= self.flow_share <= 1.0:
            raise VidmocapError(f"flow_share {self.flow_share}: expected 0 to 1")
        if not 0.0 < self.flow_scale <= 1.0:
            raise VidmocapError(f"flow_scale {self.flow_scale}: expected above 0, at most 1")
        if not 0.0 <= self.keyframe_template_share <= 1.0:
            raise VidmocapError(f"keyframe_template_share {self.keyframe_template_share}: "
                                "expected 0 to 1")
        if self.loss_flow_slack < 0.0 or self.loss_flow_span <= 0.0:
            raise VidmocapError(f"loss_flow_slack {self.loss_flow_slack}, loss_flow_span "
                                f"{self.loss_flow_span}: expected slack >= 0 and span above 0")
        if not 0.0 <= self.interpolate_below <= 1.0:
            raise VidmocapError(f"interpolate_below {self.interpolate_below}: expected 0 to 1")
        if self.rise_weight < 0.0 or self.rise_slack < 0.0 or self.rise_scale <= 0.0:
            raise VidmocapError(f"rise_weight {self.rise_weight}, rise_slack {self.rise_slack}, "
                                f"rise_scale {self.rise_scale}: expected weight and slack >= 0, "
                                "scale above 0")
        if self.loss_start_frames < 1:
            raise VidmocapError(f"loss_start_frames {self.loss_start_frames}: expected >= 1")
        if not 0.0 <= self.borrow_shin_below < 1.0:
            raise VidmocapError(f"borrow_shin_below {self.borrow_shin_below}: expected 0 to "
                                "under 1")
        if self.loss_level_power < 0.0:
            raise VidmocapError(f"loss_level_power {self.loss_level_power}: expected >= 0")
