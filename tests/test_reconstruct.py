"""core.skeleton.solve.solve on synthetic walks seen by a known camera (core.sample)."""

import numpy as np
import pytest

from core.skeleton.camera import CameraSpec
from core.errors import VidmocapError
from core.io.formats import Tracks
from core.sample.metrics import score_3d
from core.skeleton.reconstruct import SolveOptions, presmooth_tracks
from core.skeleton.solve import solve
from core.body import BONES, JOINT_INDEX
from core.sample import look_at_camera, project, walk_motion, world_to_camera

FOCAL = 900.0
SIZE = (960, 540)


def _walk_clip(frames=60, heading_deg=0.0, seed=3, distance_m=6.0, focal_px=FOCAL,
               noise_px=0.0, rng=None):
    world = walk_motion(frames, fps=30.0, height_m=1.75, speed_mps=1.0, heading_deg=heading_deg,
                        seed=seed)
    camera = look_at_camera((0.0, -distance_m, 1.3), (0.0, 0.0, 0.9), focal_px=focal_px,
                            image_size=SIZE)
    xy = project(world, camera)
    if noise_px > 0:
        xy = xy + rng.normal(0.0, noise_px, xy.shape)
    tracks = Tracks(SIZE, 30.0, np.arange(1, frames + 1), xy, np.ones((frames, 16)))
    return tracks, world_to_camera(world, camera)


@pytest.fixture(scope="module")
def walk():
    tracks, truth = _walk_clip()
    return tracks, truth, solve(tracks, camera=CameraSpec(focal_px=FOCAL), height_m=1.75)


def test_walk_is_recovered(walk):
    tracks, truth, skeleton = walk
    scores = score_3d(skeleton.xyz, truth)
    assert scores["mpjpe_mm"] < 60.0
    assert scores["pa_mpjpe_mm"] < 60.0
    assert scores["abs_mpjpe_mm"] < 90.0
    assert skeleton.focal_px == FOCAL
    assert skeleton.principal_point == pytest.approx([479.5, 269.5])
    # the refinement keeps the bones rigid
    assert scores["bone_spread_mm"] < 2.0


def test_walk_depth_flips_are_resolved(walk):
    _tracks, truth, skeleton = walk
    agree = []
    for _name, head, tail in BONES:
        true_dz = truth[:, JOINT_INDEX[tail], 2] - truth[:, JOINT_INDEX[head], 2]
        ours_dz = skeleton.xyz[:, JOINT_INDEX[tail], 2] - skeleton.xyz[:, JOINT_INDEX[head], 2]
        length = np.linalg.norm(truth[:, JOINT_INDEX[tail]] - truth[:, JOINT_INDEX[head]], axis=1)
        clear = np.abs(true_dz) > 0.3 * length  # bones clearly towards or away from the camera
        agree.extend((np.sign(true_dz) == np.sign(ours_dz))[clear])
    assert np.mean(agree) > 0.85
    # the legs, relative to the pelvis, stay close to the truth on most frames
    pelvis = JOINT_INDEX["pelvis"]
    for joint in ("knee_l", "knee_r", "ankle_l", "ankle_r"):
        j = JOINT_INDEX[joint]
        error = np.linalg.norm((skeleton.xyz[:, j] - skeleton.xyz[:, pelvis])
                               - (truth[:, j] - truth[:, pelvis]), axis=1)
        assert np.median(error) < 0.10, joint
        assert error.mean() < 0.15, joint


def test_world_frame_stands_on_the_floor(walk):
    _tracks, truth, skeleton = walk
    world = skeleton.extra["world"]
    rotation, translation = np.asarray(world["R_cam_to_world"]), np.asarray(world["t_cam_to_world"])
    assert rotation @ rotation.T == pytest.approx(np.eye(3), abs=1e-6)
    xyz = skeleton.xyz @ rotation.T + translation
    ankles = xyz[:, [JOINT_INDEX["ankle_l"], JOINT_INDEX["ankle_r"]], 2]
    assert abs(np.quantile(ankles, 0.02) - 0.039 * 1.75) < 0.01
    # the head is above the pelvis on every frame
    assert np.all(xyz[:, JOINT_INDEX["head_top"], 2] > xyz[:, JOINT_INDEX["pelvis"], 2] + 0.3)
    assert set(skeleton.extra["bone_lengths"]) == {name for name, _h, _t in BONES}


def test_clip_wide_depth_choice_beats_frame_by_frame():
    tracks, truth = _walk_clip(frames=45, heading_deg=0.0, seed=5)
    camera = CameraSpec(focal_px=FOCAL)
    clip_wide = solve(tracks, camera=camera, options=SolveOptions(refine=False))
    paper = solve(tracks, camera=camera, options=SolveOptions(refine=False,
                                                              clip_depth_choice=False))
    assert score_3d(clip_wide.xyz, truth)["mpjpe_mm"] < score_3d(paper.xyz, truth)["mpjpe_mm"]


def test_focal_estimation_recovers_a_known_focal(rng):
    """Conditions: a walk towards the camera from 3.5 m to 1.5 m, 60 frames, a 60 degree
    horizontal field of view (831 px on 960 px), 0.5 px of noise on every joint: within 15 %.

    (Measured on 8 such walks, 3-4 m, 60-69 degrees: -16 % to +32 %, median |error| 12 %;
    at 6 m or beyond the clip shows too little perspective, see docs/reconstruction.md.)
    """
    focal = 480.0 / np.tan(np.radians(30.0))
    tracks, _truth = _walk_clip(frames=60, distance_m=3.5, focal_px=focal, noise_px=0.5, rng=rng)
    skeleton = solve(tracks, camera=None)
    # the feet leave the image on most frames: the upright-figure cue is refused
    assert skeleton.extra["focal"]["source"] == "estimated (bone lengths)"
    assert skeleton.focal_px == pytest.approx(focal, rel=0.15)


def _tracks_with(xy):
    return Tracks(SIZE, 30.0, np.arange(1, len(xy) + 1), xy, np.ones(xy.shape[:2]))


def test_degenerate_inputs_give_one_line_errors():
    tracks, _truth = _walk_clip(frames=10)
    cases = []
    with_nan = tracks.xy.copy()
    with_nan[4, JOINT_INDEX["wrist_l"]] = np.nan
    cases.append((_tracks_with(with_nan), "NaN"))
    cases.append((_tracks_with(tracks.xy[:1]), "at least two"))
    collinear = tracks.xy.copy()
    sl, sr = collinear[0, JOINT_INDEX["shoulder_l"]], collinear[0, JOINT_INDEX["shoulder_r"]]
    collinear[0, JOINT_INDEX["chest"]] = 0.5 * (sl + sr)
    cases.append((_tracks_with(collinear), "collinear"))
    tiny = tracks.xy.copy()
    tiny[0, [JOINT_INDEX[j] for j in ("shoulder_l", "shoulder_r", "chest")]] = [300.0, 200.0]
    cases.append((_tracks_with(tiny), "zero size"))
    for bad, words in cases:
        with pytest.raises(VidmocapError, match=words) as err:
            solve(bad, camera=CameraSpec(focal_px=FOCAL))
        assert "\n" not in str(err.value)


def test_joints_behind_the_camera_are_an_error():
    tracks, _truth = _walk_clip(frames=10)
    # a 2 px focal length puts the body centimetres from the lens, the limbs behind it
    with pytest.raises(VidmocapError, match="behind the camera"):
        solve(tracks, camera=CameraSpec(focal_px=2.0))


def test_a_joint_lost_with_low_confidence_does_not_drag_the_body(rng):
    """The right knee's track 47 px off on 10 of 60 frames, flagged with confidence 0.05 (a
    tracker losing a joint): the tracks' smoothing and the bone lengths weigh frames by
    confidence, so the body keeps its size and depth (measured: mpjpe 53 mm, the other joints on
    those frames 88 mm, 47 mm clean; with the smoothing unweighted 86 and 214 mm; without either
    weighting 133 mm and 850 mm)."""
    tracks, truth = _walk_clip(frames=60, seed=3, noise_px=0.5, rng=rng)
    camera = CameraSpec(focal_px=FOCAL)
    clean = score_3d(solve(tracks, camera=camera).xyz, truth)["mpjpe_mm"]
    xy, confidence = tracks.xy.copy(), tracks.confidence.copy()
    knee = JOINT_INDEX["knee_r"]
    xy[20:30, knee] += [40.0, -25.0]
    confidence[20:30, knee] = 0.05
    lost = solve(Tracks(SIZE, 30.0, tracks.frames, xy, confidence), camera=camera)
    assert score_3d(lost.xyz, truth)["mpjpe_mm"] < clean + 40.0
    others = np.delete(np.linalg.norm(lost.xyz[20:30] - truth[20:30], axis=2), knee, axis=1)
    assert others.mean() < 0.11


def test_smoothing_lets_a_lost_joint_go():
    """A still track with one frame 40 px off at confidence 0: the confidence-weighted smoothing
    keeps its neighbours within a few hundredths of a pixel (unweighted: 8.5 px on the next
    frame) and puts the lost frame back on the track."""
    xy = np.full((21, 16, 2), 100.0)
    confidence = np.ones((21, 16))
    xy[10, 3] += 40.0
    confidence[10, 3] = 0.0
    smooth = presmooth_tracks(xy, confidence, 1.5)
    assert np.abs(smooth - 100.0).max() < 0.05
    assert np.array_equal(presmooth_tracks(xy, confidence, 0.0), xy)


@pytest.mark.parametrize("height_m, ok", [(0.5, True), (2.5, True), (0.49, False), (2.51, False),
                                          (float("nan"), False)])
def test_height_limits_are_the_skeleton_models(height_m, ok):
    from core.body import HEIGHT_RANGE_M
    assert HEIGHT_RANGE_M == (0.5, 2.5)
    tracks, _truth = _walk_clip(frames=6)
    options = SolveOptions(refine=False)
    if ok:
        solve(tracks, camera=CameraSpec(focal_px=FOCAL), height_m=height_m, options=options)
    else:
        with pytest.raises(VidmocapError, match="between 0.5 and 2.5 m"):
            solve(tracks, camera=CameraSpec(focal_px=FOCAL), height_m=height_m, options=options)


class _Stop(Exception):
    pass


@pytest.mark.parametrize("camera", [CameraSpec(focal_px=FOCAL), CameraSpec()],
                         ids=["focal given", "focal estimated"])
def test_progress_is_percent_often_and_raising_in_it_stops_the_solve(camera):
    """Build Skeleton's Esc: the solve reports in percent, rising, many times inside its long
    steps (every focal candidate, every refinement evaluation), and an exception raised by the
    callback comes out of solve at once."""
    tracks, _truth = _walk_clip(frames=20)
    calls = []
    solve(tracks, camera=camera, height_m=1.75,
          progress=lambda done, total, message="": calls.append((done, total, message)))
    done = [d for d, _t, _m in calls]
    assert all(t == 100 for _d, t, _m in calls) and done == sorted(done) and done[-1] == 100
    refining = [c for c in calls if c[2] == "refining over the clip"]
    assert len(refining) >= 5
    if camera.focal_px is None:
        assert len([c for c in calls if c[2] == "estimating the focal length"]) >= 13
    stop_at = len(calls) // 2

    def stopping(done, total, message=""):
        stopping.calls += 1
        if stopping.calls == stop_at:
            raise _Stop
    stopping.calls = 0
    with pytest.raises(_Stop):
        solve(tracks, camera=camera, height_m=1.75, progress=stopping)
    assert stopping.calls == stop_at
