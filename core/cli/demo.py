"""``python -m core demo --out-dir D [--frames N]``: the main job on the built-in sample clip.

Steps (each a function, so later steps - reconstruction, Blender - slot in after them):
1. ``make_sample``: render the built-in sample, a person walking before a cluttered room
   (core.sample, 960x540, 30 fps), into D/sample/ (clip.mp4, markers.json, gt.json);
2. ``track_sample``: track its 16 joints from the frame-one markers (core.tracks.tracker) -> D/tracks.json;
3. ``draw_tracks``: the overlay movie D/overlay.mp4 and the contact sheet D/contact_sheet.png
   (the tracked skeleton in colour, the sample's ground truth as thin magenta lines);
4. ``score_tracks``: the 2D score of the tracks against the sample's own ground truth
   (core.sample.metrics, the benchmark's definitions).
"""

import os
from dataclasses import dataclass, field

from ..errors import VidmocapError
from ..io.formats import read_markers, write_tracks
from ..io.overlay import write_contact_sheet, write_overlay_video
from ..progress import StderrProgress
from ..body import JOINTS
from ..tracks.tracker import track_clip
from ..io.video import open_video

SAMPLE_MOTION = "walk"
SAMPLE_IMAGE_SIZE = (960, 540)
SAMPLE_SEED = 2
SAMPLE_FRAMES = 90


@dataclass
class DemoResult:
    """What the demo made: sample (core.sample.SyntheticCase), tracks (core.io.formats.Tracks),
    files {what: str path} in the order written, scores {metric: float} (core.sample.metrics.score_2d),
    scores_3d {metric: float} (core.sample.metrics.score_3d; only when the demo reconstructed in 3D)."""
    out_dir: str
    sample: object = None
    tracks: object = None
    files: dict = field(default_factory=dict)
    scores: dict = field(default_factory=dict)
    scores_3d: dict = field(default_factory=dict)


def make_sample(result, *, n_frames=SAMPLE_FRAMES, progress=None):
    """Step 1: render the built-in sample case into out_dir/sample/."""
    from ..sample import render_case  # the sample stays outside the extension zip
    folder = os.path.join(result.out_dir, "sample")
    result.sample = render_case(folder, motion=SAMPLE_MOTION, n_frames=n_frames,
                                image_size=SAMPLE_IMAGE_SIZE, seed=SAMPLE_SEED, progress=progress)
    result.files["sample clip"] = result.sample.clip_path
    result.files["sample markers"] = result.sample.markers_path
    result.files["sample ground truth"] = result.sample.gt_path


def track_sample(result, *, progress=None):
    """Step 2: track the sample from its frame-one markers; writes out_dir/tracks.json."""
    source = open_video(result.sample.clip_path)
    markers = read_markers(result.sample.markers_path)
    result.tracks = track_clip(source, markers, progress=progress)
    path = os.path.join(result.out_dir, "tracks.json")
    write_tracks(path, result.tracks)
    result.files["tracks"] = path


def draw_tracks(result, *, progress=None):
    """Step 3: overlay.mp4 and contact_sheet.png of the tracks over the sample's frames."""
    source = open_video(result.sample.clip_path)
    rows = result.tracks.frames - 1
    truth = result.sample.xy[rows]
    overlay = os.path.join(result.out_dir, "overlay.mp4")
    write_overlay_video(source, result.tracks, overlay, reference=truth, progress=progress)
    sheet = os.path.join(result.out_dir, "contact_sheet.png")
    write_contact_sheet(source, result.tracks, sheet, reference=truth)
    result.files["overlay video"] = overlay
    result.files["contact sheet"] = sheet


def score_tracks(result):
    """Step 4: pck10, pck20, lost, mean_err of the tracks against the sample's ground truth."""
    from ..sample.metrics import score_2d
    rows = result.tracks.frames - 1
    result.scores = score_2d(result.tracks.xy, result.sample.xy[rows],
                             result.sample.visible[rows], range(len(JOINTS)))


def score_skeleton(result, skeleton):
    """The 3D score of a reconstruction (core.io.formats.Skeleton3D of the sample) against the
    sample's camera-space ground truth: mpjpe, pa_mpjpe, ... in mm (core.sample.metrics.score_3d)."""
    from ..sample.metrics import score_3d
    result.scores_3d = score_3d(skeleton.xyz, result.sample.xyz_cam[skeleton.frames - 1])


def run_demo(out_dir, *, n_frames=SAMPLE_FRAMES, progress_factory=StderrProgress):
    """Run every step into ``out_dir``; returns DemoResult. progress_factory(label) -> callback."""
    result = DemoResult(out_dir=str(out_dir))
    try:
        os.makedirs(result.out_dir, exist_ok=True)
    except OSError as err:
        raise VidmocapError(f"{result.out_dir}: cannot create the output folder "
                            f"({err.strerror})") from None
    make_sample(result, n_frames=n_frames, progress=progress_factory("render sample"))
    track_sample(result, progress=progress_factory("track"))
    draw_tracks(result, progress=progress_factory("overlay"))
    score_tracks(result)
    return result


def check_demo_options(args, *, out_dir_option="--out-dir"):
    """Every option of ``demo`` and its output folder, checked before any work
    (``out_dir_option``: how the folder was given, for the message)."""
    from .common import check_output_folder

    if args.frames < 2:
        raise VidmocapError(f"--frames {args.frames}: the sample needs at least 2 frames")
    check_output_folder(args.out_dir, out_dir_option)


def demo_command(args):
    check_demo_options(args)
    print_summary(run_demo(args.out_dir, n_frames=args.frames))


def print_summary(result):
    """Print where the demo wrote each file and its 2D score on stdout."""
    width = max(len(k) for k in result.files)
    for what, path in result.files.items():
        print(f"{what:<{width}}  {path}")
    s = result.scores
    frames = result.tracks.frames
    print(f"2D score against the sample's ground truth (frames {frames[1]}-{frames[-1]}, torso "
          f"{s['torso_px']:.0f} px): pck10 {s['pck10']:.3f}  pck20 {s['pck20']:.3f}  "
          f"lost {s['lost']:.3f}  mean error {s['mean_err']:.3f} torso")
    if result.scores_3d:
        s = result.scores_3d
        print(f"3D score against the sample's ground truth (camera space): mpjpe "
              f"{s['mpjpe_mm']:.0f} mm  pa_mpjpe {s['pa_mpjpe_mm']:.0f} mm  (from the "
              "tracks above; docs/benchmark.md has the bench's)")


def add_parsers(sub):
    p = sub.add_parser("demo", help="the main job on the built-in sample clip (render, track, "
                                    "overlay video, contact sheet, score)")
    p.add_argument("--out-dir", required=True, help="folder for the sample and the results")
    p.add_argument("--frames", type=int, default=SAMPLE_FRAMES,
                   help=f"length of the sample clip in frames (default {SAMPLE_FRAMES})")
    p.set_defaults(handler=demo_command)
