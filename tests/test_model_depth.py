"""The landmark model's 3D as the solve's depth-order cue (core.skeleton.model_depth), and tracks.json's
optional model fields: known answers on seeded synthetic clips."""

import json

import numpy as np
import pytest

from core.skeleton import model_depth
from core.skeleton.camera import CameraSpec
from core.io.formats import Tracks, read_tracks, write_tracks
from core.sample.metrics import score_3d
from core.skeleton.reconstruct import SolveOptions
from core.skeleton.solve import solve
from core.body import BONES, JOINT_INDEX, JOINTS
from core.sample import look_at_camera, project, walk_motion, world_to_camera

FOCAL = 900.0
SIZE = (960, 540)
LIMB_BONES = ("elbow_l", "wrist_l", "elbow_r", "wrist_r", "knee_l", "ankle_l", "knee_r", "ankle_r")


def _walk_facing(frames=60):
    """A walk towards the camera (arms and legs swinging along the view: near/far the geometry
    cannot tell), 1 px of seeded noise: (Tracks, (F, 16, 3) true camera-space joints m)."""
    world = walk_motion(frames, fps=30.0, height_m=1.75, speed_mps=1.0, heading_deg=0.0, seed=3)
    centre = world[:, 3].mean(axis=0)
    camera = look_at_camera((centre[0], centre[1] - 6.0, 1.3), (centre[0], centre[1], 0.9),
                            focal_px=FOCAL, image_size=SIZE)
    xy = project(world, camera) + np.random.default_rng(1).normal(0.0, 1.0, (frames, 16, 2))
    tracks = Tracks(SIZE, 30.0, np.arange(1, frames + 1), xy, np.ones((frames, 16)))
    return tracks, world_to_camera(world, camera)


def _noisy_cue(truth, rng, *, flip=0.15, noise_m=0.03):
    """A model cue made from the true 3D: hips-centred, 3 cm of noise, and on a share ``flip``
    of the frames each limb bone's depth turned over (the child reflected in depth about its
    parent), as a loose learned model gets some bones wrong."""
    cue = truth - truth[:, [JOINT_INDEX["pelvis"]]] + rng.normal(0.0, noise_m, truth.shape)
    for joint, parent in model_depth.CUE_BONES:
        if joint in LIMB_BONES:
            bad = rng.random(len(cue)) < flip
            cue[bad, JOINT_INDEX[joint], 2] = (2.0 * cue[bad, JOINT_INDEX[parent], 2]
                                               - cue[bad, JOINT_INDEX[joint], 2])
    return cue


def _right_limb_depths(xyz, truth):
    """How many limb joint-frames whose bone clearly points towards or away from the camera
    (true relative depth over 0.3) the solve puts on the right side."""
    ray = truth[:, JOINT_INDEX["chest"]]
    ray = ray / np.linalg.norm(ray, axis=1, keepdims=True)
    right = 0
    for joint, parent in model_depth.CUE_BONES:
        if joint in LIMB_BONES:
            a, b = JOINT_INDEX[joint], JOINT_INDEX[parent]
            true = model_depth.solved_depths(truth[:, a] - truth[:, b], ray)
            solved = model_depth.solved_depths(xyz[:, a] - xyz[:, b], ray)
            clear = np.abs(true) > 0.3
            right += int(np.sum(np.sign(true[clear]) == np.sign(solved[clear])))
    return right


@pytest.fixture(scope="module")
def facing_walk():
    tracks, truth = _walk_facing()
    camera = CameraSpec(focal_px=FOCAL)
    plain = solve(tracks, camera=camera, height_m=1.75)
    cued = Tracks(tracks.image_size, tracks.fps, tracks.frames, tracks.xy, tracks.confidence,
                  model_presence=np.ones(len(truth)),
                  model_xyz=_noisy_cue(truth, np.random.default_rng(7)))
    return tracks, truth, plain, cued, solve(cued, camera=camera, height_m=1.75)


def test_cue_fixes_the_depth_order_the_geometry_cannot_decide(facing_walk):
    _tracks, truth, plain, _cued, with_cue = facing_walk
    # measured 63.9 -> 52.0 mm, 167 -> 171 limb joint-frames right of 184 clear ones
    assert score_3d(with_cue.xyz, truth)["mpjpe_mm"] < score_3d(plain.xyz, truth)["mpjpe_mm"] - 10
    assert _right_limb_depths(with_cue.xyz, truth) >= _right_limb_depths(plain.xyz, truth) + 3
    assert score_3d(with_cue.xyz, truth)["mpjpe_mm"] < 58.0


def test_without_the_cue_the_solve_is_unchanged(facing_walk):
    _tracks, _truth, plain, cued, _with_cue = facing_walk
    # the cue switched off on tracks that carry it: bit-identical to tracks without it
    off = solve(cued, camera=CameraSpec(focal_px=FOCAL), height_m=1.75,
                options=SolveOptions(model_depth=False))
    assert np.array_equal(off.xyz, plain.xyz)
    assert off.extra == plain.extra


def test_relative_depths_known_answer():
    xyz = np.zeros((1, 16, 3))
    # the elbow 0.3 m right of the shoulder and 0.4 m further from the camera: 0.4 / 0.5
    xyz[0, JOINT_INDEX["elbow_l"]] = [0.3, 0.0, 0.4]
    depth = model_depth.relative_depths(xyz)
    assert depth[0, JOINT_INDEX["elbow_l"]] == pytest.approx(0.8)
    # a zero-length bone and the chest (the root of the key triangle) carry no cue
    assert np.isnan(depth[0, JOINT_INDEX["wrist_r"]]) and np.isnan(depth[0, JOINT_INDEX["chest"]])
    assert np.isnan(model_depth.relative_depths(np.full((1, 16, 3), np.nan))).all()


def test_frame_reflection_follows_the_solved_torso():
    # a torso turned 45 degrees (its left shoulder further away), 3 m in front of the camera
    key = np.array([[[0.14, -0.4, 3.14], [-0.14, -0.4, 2.86], [0.0, -0.25, 3.0]]] * 4)
    model = np.zeros((4, 16, 3))
    model[:, JOINT_INDEX["shoulder_l"]] = [0.14, -0.4, 0.14]
    model[:, JOINT_INDEX["shoulder_r"]] = [-0.14, -0.4, -0.14]
    torso = model_depth.torso_cue(model)
    reflected = torso.copy()
    reflected[2:] *= -1.0
    np.testing.assert_array_equal(model_depth.frame_reflection(torso, key), [1, 1, 1, 1])
    np.testing.assert_array_equal(model_depth.frame_reflection(reflected, key), [1, 1, -1, -1])


def test_group_cue_cost_prefers_the_state_the_cue_names():
    # two states of one bone from a known parent: towards (0) and away from (1) the camera
    ray = np.array([[0.0, 0.0, 1.0]])
    states = np.array([[[[0.3, 0.0, 2.6]], [[0.3, 0.0, 3.4]]]])
    anchors = {"shoulder_l": np.array([[0.0, 0.0, 3.0]])}
    cue = np.full((1, 16), np.nan)
    cue[0, JOINT_INDEX["elbow_l"]] = 0.7
    cost = model_depth.group_cue_cost(states, [("elbow_l", "shoulder_l")], anchors, cue, ray,
                                      sigma=0.3)
    assert cost[0, 1] < cost[0, 0]
    # no cue: no cost
    cue[:] = np.nan
    assert not model_depth.group_cue_cost(states, [("elbow_l", "shoulder_l")], anchors, cue,
                                          ray, sigma=0.3).any()


def test_tracks_model_fields_round_trip(tmp_path, rng):
    frames = 3
    xyz = rng.normal(0.0, 0.3, (frames, 16, 3))
    xyz[1, JOINT_INDEX["wrist_l"]] = np.nan
    presence = np.array([0.9, np.nan, 1.0])
    tracks = Tracks((64, 48), 30.0, np.arange(1, frames + 1), rng.uniform(0, 40, (frames, 16, 2)),
                    np.ones((frames, 16)), model_presence=presence, model_xyz=xyz)
    path = tmp_path / "tracks.json"
    write_tracks(path, tracks)
    data = json.loads(path.read_text())
    assert data["model_presence"][1] is None and data["model_3d"]["units"] == "m"
    assert data["model_3d"]["joints"]["wrist_l"][1] is None
    back = read_tracks(path)
    np.testing.assert_allclose(back.model_presence, presence, atol=1e-4, equal_nan=True)
    np.testing.assert_allclose(back.model_xyz, xyz, atol=1e-4, equal_nan=True)
    # a file without the fields reads as None
    del data["model_presence"], data["model_3d"]
    path.write_text(json.dumps(data))
    old = read_tracks(path)
    assert old.model_presence is None and old.model_xyz is None
    assert set(data["joints"]) == set(JOINTS)


def test_cue_prior_follows_the_stated_point_error():
    from core.skeleton.refine import EXACT_2D_CUE, TRACKED_CUE, cue_prior
    from core.skeleton.reconstruct import MODEL_DEPTH_SIGMA
    from core.skeleton.refine import JOINT_DEPTH_SIGMA_M
    assert cue_prior(None) == EXACT_2D_CUE
    assert cue_prior(0.044) == TRACKED_CUE
    # tracked 2D: the cue at its own error, robust from 3 of it; exact 2D: looser
    assert TRACKED_CUE[0] == MODEL_DEPTH_SIGMA and TRACKED_CUE[1] == 3.0
    assert EXACT_2D_CUE[0] > TRACKED_CUE[0]
    # the joints' depths: tracked 2D only
    assert TRACKED_CUE[3] == JOINT_DEPTH_SIGMA_M and EXACT_2D_CUE[3] is None


def test_joint_depths_known_answer():
    """The model's depth of each joint behind the pelvis, scaled from its body to the solve's:
    a model body of 15 bones 0.2 m long each (3 m) scaled to 4.5 m makes a joint 0.2 m behind
    the pelvis 0.3 m behind; the pelvis is 0, a frame without the model's 3D NaN."""
    xyz = np.zeros((3, len(JOINTS), 3))
    # every joint 0.2 m along x from its neighbour towards the pelvis (the tree walked out
    # from the pelvis); the wrist then turned 0.2 m behind its elbow
    positions = np.zeros((len(JOINTS), 3))
    done = {"pelvis"}
    pending = list(BONES)
    while pending:
        for bone in list(pending):
            _name, head, tail = bone
            if head in done or tail in done:
                known, new = (head, tail) if head in done else (tail, head)
                positions[JOINT_INDEX[new]] = positions[JOINT_INDEX[known]] + [0.2, 0.0, 0.0]
                done.add(new)
                pending.remove(bone)
    positions[JOINT_INDEX["wrist_l"], 2] = 0.2
    positions[JOINT_INDEX["wrist_l"], 0] -= 0.2
    xyz[:] = positions
    xyz[2] = np.nan
    tracks = Tracks((640, 360), 30.0, np.arange(1, 4), np.zeros((3, 16, 2)), np.ones((3, 16)),
                    model_presence=np.ones(3), model_xyz=xyz)
    assert model_depth.model_body_size_m(xyz) == pytest.approx(3.0)
    behind = model_depth.joint_depths(tracks, 0.0, 4.5)
    assert behind[0, JOINT_INDEX["wrist_l"]] == pytest.approx(0.3)
    assert behind[1, JOINT_INDEX["pelvis"]] == 0.0
    assert np.isnan(behind[2]).all()



def _drifted_walk():
    """The facing walk's tracks off by a tracker's sustained error (0.044 of the torso per
    coordinate, drifting over about ten frames), stated as their point error, with the noisy
    cue: (Tracks, (F, 16, 3) true camera-space joints m)."""
    from scipy.ndimage import gaussian_filter1d
    tracks, truth = _walk_facing()
    rng = np.random.default_rng(11)
    torso = float(np.median(np.linalg.norm(tracks.xy[:, JOINT_INDEX["neck"]]
                                           - tracks.xy[:, JOINT_INDEX["pelvis"]], axis=1)))
    drift = gaussian_filter1d(rng.normal(0.0, 1.0, tracks.xy.shape), 3.0, axis=0)
    drift *= 0.044 * torso / drift.std()
    noisy = Tracks(tracks.image_size, tracks.fps, tracks.frames, tracks.xy + drift,
                   tracks.confidence, model_presence=np.ones(len(truth)),
                   model_xyz=_noisy_cue(truth, np.random.default_rng(7)), point_error=0.044)
    return noisy, truth


def test_tracked_2d_leans_on_the_cue(monkeypatch):
    """2D off by a tracker's sustained error (0.044 of the torso per coordinate, drifting over
    about ten frames), stated as the tracks' point error: the depth prior at the cue's own error
    brings the solve nearer the truth than the exact-2D prior on the same tracks."""
    from core.skeleton import refine
    noisy, truth = _drifted_walk()
    camera = CameraSpec(focal_px=FOCAL)
    tracked = score_3d(solve(noisy, camera=camera, height_m=1.75).xyz, truth)
    monkeypatch.setattr(refine, "TRACKED_CUE", refine.EXACT_2D_CUE)
    loose = score_3d(solve(noisy, camera=camera, height_m=1.75).xyz, truth)
    # measured 134.6 -> 64.8 mm, accel 6.90 -> 6.12 mm (the joints' depths included)
    assert tracked["mpjpe_mm"] < loose["mpjpe_mm"] - 15.0
    assert tracked["accel_mm"] < loose["accel_mm"] + 0.5


def test_tracked_2d_takes_the_model_joint_depths(monkeypatch):
    """The same tracked walk as above: the model's depths of the joints behind the pelvis (its
    3D, scaled to the solve's body) as a prior of their own bring the solve nearer the truth
    than the bones' relative depths alone."""
    from core.skeleton import refine
    noisy, truth = _drifted_walk()
    camera = CameraSpec(focal_px=FOCAL)
    joints = score_3d(solve(noisy, camera=camera, height_m=1.75).xyz, truth)
    monkeypatch.setattr(refine, "TRACKED_CUE", refine.TRACKED_CUE[:3] + (None,))
    bones = score_3d(solve(noisy, camera=camera, height_m=1.75).xyz, truth)
    # measured 103.8 -> 64.8 mm, accel 6.45 -> 6.12 mm
    assert joints["mpjpe_mm"] < bones["mpjpe_mm"] - 25.0
    assert joints["accel_mm"] < bones["accel_mm"] + 0.3
