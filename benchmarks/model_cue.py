"""The landmark model's 3D on a bench case, for the 3D rows "from ground-truth 2D".

    model_cue_tracks(case, work) -> core.io.formats.Tracks (gt 2D + model_presence + model_xyz)
    python benchmarks/model_cue.py [--clips ../shared/bench/clips] [--only NAME,...] --work DIR

The rows from true 2D measure the solve, not the tracker, so the cue comes from the model run on
the clip's own images in a crop around the true 2D joints (their box, turned to the body's axis:
the hips' centre towards the head top), not from our tracker's crops. Each frame's raw model
outputs are cached in WORK/CASE/model_cue.npz (about 60 ms of network per frame). The model's
left/right labelling is taken per frame as the one (as given or mirrored) whose 2D limb joints
lie nearer the true 2D (a faceless figure is often read from behind); the tracker's rows use the
tracker's own labelling instead. WORK/CASE/gt-cue.tracks.json is written beside the cache.
"""

import argparse
import os
import sys
import time

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if REPO not in sys.path:
    sys.path.insert(0, REPO)

import numpy as np  # noqa: E402

from benchmarks.cases import find_cases, load_case, tracks_from_ground_truth  # noqa: E402
from core.io.formats import write_tracks  # noqa: E402
from core.tracks.landmarks import (LIMB_LANDMARK, MIRROR, LandmarkModel, crop_from_points,  # noqa: E402
                            joints_from_landmarks)
from core.body import JOINT_INDEX  # noqa: E402
from core.io.video import open_video  # noqa: E402

CACHE_FILE = "model_cue.npz"
TRACKS_FILE = "gt-cue.tracks.json"
# the crop's side over the true joints' box (the joints stop at the ankles and wrists; the feet,
# the hands and the hair reach beyond them)
CROP_MARGIN = 1.3
LIMB = [JOINT_INDEX[name] for name in LIMB_LANDMARK]


def body_up(xy):
    """The body's up in the image from true joints (16, 2) px: hips' centre to head top (2,)."""
    hips = (xy[JOINT_INDEX["hip_l"]] + xy[JOINT_INDEX["hip_r"]]) / 2.0
    return xy[JOINT_INDEX["head_top"]] - hips


def run_model(case, model, log=None):
    """Raw model outputs on every frame of ``case``: {"xy": (F, 39, 2) px, "world": (F, 39, 3) m,
    "visibility": (F, 39), "presence": (F, 39), "pose_presence": (F,)}; crops from the true 2D."""
    video = open_video(case.clip_path, fps=case.fps)
    first, last = int(case.frames[0]), int(case.frames[-1])
    out = {"xy": [], "world": [], "visibility": [], "presence": [], "pose_presence": []}
    for k, (_number, image) in enumerate(video.frames(first, last)):
        xy = case.true_xy[k]
        landmarks = model.run(image, crop_from_points(xy, body_up(xy), margin=CROP_MARGIN))
        for key in out:
            out[key].append(getattr(landmarks, key))
        if log and k % 30 == 0:
            log(f"{case.name}: frame {k + 1}/{len(case.frames)}")
    return {key: np.asarray(value, dtype=np.float64) for key, value in out.items()}


def cached_outputs(case, work, model=None, log=None):
    """run_model's outputs, read from WORK/CASE/model_cue.npz when there, else run and cached."""
    path = os.path.join(work, case.name, CACHE_FILE)
    if os.path.exists(path):
        with np.load(path) as data:
            return {key: data[key] for key in data.files}
    outputs = run_model(case, model or LandmarkModel(), log=log)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    np.savez(path + ".tmp.npz", **outputs)
    os.replace(path + ".tmp.npz", path)
    return outputs


def matched_labelling(model_xy, true_xy):
    """Per frame, whether the mirrored labelling of the model's landmarks (F, 39, 2) fits the
    true joints (F, 16, 2) better on the 12 limb joints: (F,) bool."""
    direct = np.stack([joints_from_landmarks(p) for p in model_xy])[:, LIMB]
    mirrored = np.stack([joints_from_landmarks(p[MIRROR]) for p in model_xy])[:, LIMB]
    err_direct = np.linalg.norm(direct - true_xy[:, LIMB], axis=2).sum(axis=1)
    err_mirrored = np.linalg.norm(mirrored - true_xy[:, LIMB], axis=2).sum(axis=1)
    return err_mirrored < err_direct


def model_joints_3d(outputs, mirror):
    """Our 16 joints' 3D from the world landmarks (F, 39, 3), each frame's labelling mirrored
    where ``mirror`` (F,) bool: (F, 16, 3) metres, image axes, hips-centred."""
    world = outputs["world"]
    return np.stack([joints_from_landmarks(w[MIRROR] if m else w) for w, m in zip(world, mirror)])


def model_cue_tracks(case, work, model=None, log=None):
    """Tracks of the true 2D (confidence 1) with the model's cue from the clip's images."""
    outputs = cached_outputs(case, work, model=model, log=log)
    mirror = matched_labelling(outputs["xy"], case.true_xy)
    tracks = tracks_from_ground_truth(case)
    tracks.model_presence = outputs["pose_presence"].copy()
    tracks.model_xyz = model_joints_3d(outputs, mirror)
    return tracks


def main(argv=None):
    parser = argparse.ArgumentParser(prog="benchmarks/model_cue.py",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("--clips", default=os.path.join(os.path.dirname(REPO), "shared", "bench",
                                                        "clips"))
    parser.add_argument("--only", default="")
    parser.add_argument("--work", required=True)
    args = parser.parse_args(argv)
    only = {n for n in args.only.split(",") if n}
    model = None
    for folder in find_cases(args.clips):
        case = load_case(folder)
        if only and case.name not in only:
            continue
        model = model or LandmarkModel()
        start = time.perf_counter()
        tracks = model_cue_tracks(case, args.work, model=model)
        write_tracks(os.path.join(args.work, case.name, TRACKS_FILE), tracks)
        print(f"{case.name}: {len(case.frames)} frames, {time.perf_counter() - start:.1f} s, "
              f"presence median {np.nanmedian(tracks.model_presence):.2f}", flush=True)


if __name__ == "__main__":
    main()
