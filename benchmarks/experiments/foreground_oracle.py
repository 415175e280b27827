"""What a perfect foreground would buy the tracker: its foreground channel drawn from the truth.

    python benchmarks/experiments/foreground_oracle.py [--clips ../shared/bench/clips] [--only NAME,...]
                                           [--mode replace|min|colour] [--seeds 4] [--sigma 1.0]
                                           [--options '{...}'] [--cpu N]

The tracker's only on-body cue is the colour model's foreground probability (core.tracks.colour),
the working image's 4th channel, which the block difference reads through its hinged
middle-line term (core.tracks.morph_block, ``TrackerOptions.foreground_weight``). Any better
foreground (a background model, a segmentation) can at best be right everywhere; this script
measures that bound. On every frame the channel becomes the true skeleton's blocks
(gt.json's joints; each part's block width and extension past its tip, ``track_plan``; edges
blurred by 1.5 px): ``--mode replace``; or the colour model's probability with every pixel
outside those blocks set to 0: ``min``; or stays the colour model's: ``colour`` (the tracker
as it is, for a paired baseline). Per clip it prints the mean pck20 and lost over the jittered
seeds (markers as in jitter.py), and for seed 0 the wrong joint-frames (over 0.2 torso off,
scored joints, frames 2..N) with the share of them off the body (further than 0.12 torso from
every true bone).
"""

import argparse
import os
import sys

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, REPO)

from benchmarks import tracker_cases  # noqa: E402

BAD_TORSO = 0.2       # a wrong joint-frame: further than this from the truth (torso lengths)
ON_BODY_TORSO = 0.12  # "on the body": this close to some true bone


def true_body_mask(shape_hw, true_xy, offset, px_per_height):
    """(h, w) float32 in 0..1: the blocks of the true joints true_xy (16, 2) frame pixels over
    a crop whose corner is at offset (2,), px_per_height the body's scale (track_geometry)."""
    import cv2
    import numpy as np

    from core.body import JOINT_INDEX
    from core.tracks.colour import body_mask
    from core.tracks.plan import PARTS, anatomical_length

    segments, widths = [], []
    for part in PARTS:
        a = true_xy[JOINT_INDEX[part.anchor]] - offset
        b = true_xy[JOINT_INDEX[part.tip]] - offset
        length = max(float(np.hypot(*(b - a))), 1e-6)
        segments.append((a, b + (b - a) * part.extension))
        widths.append(part.width_ratio * (length if part.width_follows_length else
                                          px_per_height * anatomical_length(part.anchor,
                                                                            part.tip)))
    mask = body_mask(shape_hw, segments, widths).astype(np.float32)
    return cv2.GaussianBlur(mask, (0, 0), 1.5)


def off_body_share(xy, true_xy, scored):
    """Wrong joint-frames of tracks xy (F, 16, 2) against true_xy (F, 16, 2), pixels, over the
    scored joints and frames 2..N, and the share of them off the body: (int, float)."""
    import numpy as np

    from core.sample.metrics import torso_px
    from core.body import BONES, JOINT_INDEX

    torso = torso_px(true_xy)
    bad = np.linalg.norm(xy - true_xy, axis=2) > BAD_TORSO * torso
    keep = np.zeros(bad.shape, bool)
    keep[1:, list(scored)] = True
    bad &= keep
    nearest = np.full(bad.shape, np.inf)
    for _name, head, tail in BONES:
        a = true_xy[:, None, JOINT_INDEX[head]]
        ab = true_xy[:, None, JOINT_INDEX[tail]] - a
        # distance to the segment a + t ab, t clipped to 0..1
        t = np.clip(((xy - a) * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-9), 0.0, 1.0)
        nearest = np.minimum(nearest, np.linalg.norm(xy - (a + t[..., None] * ab), axis=-1))
    off = nearest > ON_BODY_TORSO * torso
    count = int(bad.sum())
    return count, float(off[bad].mean()) if count else 0.0


def oracle_run_class(mode):
    """A TrackingRun whose working image's foreground channel follows ``mode`` (docstring)."""
    import numpy as np

    from core.tracks.geometry import pixels_per_height
    from core.tracks.tracker import TrackingRun

    class OracleRun(TrackingRun):
        def __init__(self, source, markers, *, true_xy, **kwargs):
            super().__init__(source, markers, **kwargs)
            self.true_xy = true_xy
            self.true_scale = pixels_per_height(true_xy[0])

        def working_image(self, image, xy):
            work, offset = super().working_image(image, xy)
            if mode != "colour" and work.shape[2] == 4:
                # frames are tracked in order from ``first``: this image is the next one
                number = self.first + len(self.frames)
                mask = true_body_mask(work.shape[:2], self.true_xy[number - 1], offset,
                                      self.true_scale)
                work[..., 3] = mask if mode == "replace" else np.minimum(work[..., 3], mask)
            return work, offset

    return OracleRun


def main(argv=None):
    parser = argparse.ArgumentParser(prog="benchmarks/foreground_oracle.py",
                                     description=__doc__.split("\n")[0])
    tracker_cases.add_arguments(parser)
    parser.add_argument("--mode", choices=("replace", "min", "colour"), default="replace")
    parser.add_argument("--seeds", type=int, default=4)
    parser.add_argument("--sigma", type=float, default=1.0, help="marker noise, pixels")
    args = parser.parse_args(argv)
    tracker_cases.pin(args)
    import numpy as np

    from core.sample.metrics import score_2d

    run_class = oracle_run_class(args.mode)
    means = []
    for case, source, options in tracker_cases.selected_cases(args):
        pck20, lost = [], []
        for seed in range(args.seeds):
            markers = tracker_cases.jittered_markers(case.markers, seed, args.sigma)
            run = run_class(source, markers, true_xy=case.true_xy, options=options)
            for _ in run.steps():
                pass
            tracked = run.result().xy
            scores = score_2d(tracked, case.true_xy, case.visible, case.scored)
            pck20.append(scores["pck20"])
            lost.append(scores["lost"])
            if seed == 0:
                bad, off = off_body_share(tracked, case.true_xy, case.scored)
        means.append((np.mean(pck20), np.mean(lost)))
        print(f"{case.name:16s} pck20 {means[-1][0]:.3f} lost {means[-1][1]:.3f}   seed 0: "
              f"bad {bad:5d}, off the body {off:.2f}", flush=True)
    pck20_mean, lost_mean = np.mean(means, axis=0)
    print(f"{'mean':16s} pck20 {pck20_mean:.3f} lost {lost_mean:.3f}   (mode {args.mode}, "
          f"{args.seeds} seeds, sigma {args.sigma} px, options {args.options})")


if __name__ == "__main__":
    main()
