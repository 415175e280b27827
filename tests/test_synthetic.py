"""Known-answer tests of the synthetic data: motion, camera, rendered case folders."""

import json
import math

import cv2
import numpy as np
import pytest

from core.io.formats import read_markers
from core.sample.metrics import score_2d
from core.body import BONES, JOINT_INDEX, JOINTS, REST_POSE_UNIT, bone_lengths
from core.sample import (look_at_camera, project, project_camera, render_case, render_frames,
                            run_motion, walk_motion, wave_motion, world_to_camera)
from core.sample.motion import ANKLE_HEIGHT_UNIT
from core.io.video import open_video

J = JOINT_INDEX


def _left_axis(xyz):
    """(F, 3) unit vectors to the person's left, from the hips."""
    left = xyz[:, J["hip_l"]] - xyz[:, J["hip_r"]]
    return left / np.linalg.norm(left, axis=1, keepdims=True)


@pytest.mark.parametrize("height", [1.55, 1.75, 1.95])
@pytest.mark.parametrize("make", [
    lambda n, h: walk_motion(n, height_m=h, seed=4, turn_deg_per_s=25.0),
    lambda n, h: walk_motion(n, height_m=h, speed_mps=1.8),
    lambda n, h: wave_motion(n, height_m=h, seed=2),
    lambda n, h: run_motion(n, height_m=h, seed=6, turn_deg_per_s=-20.0),
    lambda n, h: run_motion(n, height_m=h, speed_mps=4.5),
])
def test_bone_lengths_are_constant_and_anatomical(make, height):
    xyz = make(150, height)
    assert xyz.shape == (150, 16, 3) and xyz.dtype == np.float64
    expected = bone_lengths(height)
    for name, head, tail in BONES:
        lengths = np.linalg.norm(xyz[:, J[tail]] - xyz[:, J[head]], axis=1)
        np.testing.assert_allclose(lengths, expected[name], atol=1e-9, err_msg=name)


@pytest.mark.parametrize("xyz", [walk_motion(120, seed=1), wave_motion(120, seed=1)],
                         ids=["walk", "wave"])
def test_standing_on_the_floor(xyz):
    ankle_height = REST_POSE_UNIT["ankle_l"][2] * 1.75
    lowest_ankle = xyz[:, [J["ankle_l"], J["ankle_r"]], 2].min(axis=1)
    np.testing.assert_allclose(lowest_ankle, ankle_height, atol=1e-12)
    assert xyz[..., 2].min() >= ankle_height - 1e-12
    # upright: the head top is high, and at most a few mm above the standing height
    assert np.all(xyz[:, J["head_top"], 2] > 0.9 * 1.75)
    assert np.all(xyz[:, J["head_top"], 2] <= 1.75 + 0.005)


@pytest.mark.parametrize("xyz", [walk_motion(200, seed=7, turn_deg_per_s=10.0),
                                 run_motion(200, seed=7, turn_deg_per_s=10.0)], ids=["walk", "run"])
def test_knees_and_elbows_bend_the_anatomical_way(xyz):
    left = _left_axis(xyz)
    for side in ("l", "r"):
        thigh = xyz[:, J[f"knee_{side}"]] - xyz[:, J[f"hip_{side}"]]
        shin = xyz[:, J[f"ankle_{side}"]] - xyz[:, J[f"knee_{side}"]]
        # a knee flexes by turning the shin backwards about the left axis: (thigh x shin).left > 0
        knee_sin = np.einsum("fi,fi->f", np.cross(thigh, shin), left)
        knee_sin /= np.linalg.norm(thigh, axis=1) * np.linalg.norm(shin, axis=1)
        assert np.all(knee_sin > 0.0), side
        assert knee_sin.max() > math.sin(math.radians(45))  # a real swing-phase flexion
        upper = xyz[:, J[f"elbow_{side}"]] - xyz[:, J[f"shoulder_{side}"]]
        fore = xyz[:, J[f"wrist_{side}"]] - xyz[:, J[f"elbow_{side}"]]
        # an elbow flexes by turning the forearm forwards: (upper x fore).left < 0
        assert np.all(np.einsum("fi,fi->f", np.cross(upper, fore), left) < 0.0), side


def test_the_waving_hand_folds_towards_the_head():
    xyz = wave_motion(90, seed=3, arm="right")
    left = _left_axis(xyz)
    upper = xyz[:, J["elbow_r"]] - xyz[:, J["shoulder_r"]]
    fore = xyz[:, J["wrist_r"]] - xyz[:, J["elbow_r"]]
    straight = xyz[:, J["elbow_r"]] + (np.linalg.norm(fore, axis=1)
                                       / np.linalg.norm(upper, axis=1))[:, None] * upper
    raised = slice(30, None)  # the arm is up after at most 0.7 s
    # once raised, the wrist lies medial (to the left, for the right arm) of the straight arm
    assert np.all(np.einsum("fi,fi->f", (xyz[:, J["wrist_r"]] - straight)[raised],
                            left[raised]) > 0.0)
    # and the hand is above the head
    assert np.all(xyz[raised, J["wrist_r"], 2] > xyz[raised, J["head_top"], 2])


def test_walk_speed_heading_and_seed():
    fps, n = 30.0, 91
    xyz = walk_motion(n, fps=fps, speed_mps=1.4, heading_deg=90.0)
    pelvis = xyz[:, J["pelvis"], :2]
    # facing heading 90 deg: R_z(90) (0, -1, 0) = (1, 0, 0); 3 s at 1.4 m/s = 4.2 m along +X
    np.testing.assert_allclose(pelvis[-1] - pelvis[0], [4.2, 0.0], atol=1e-9)
    turning = walk_motion(n, fps=fps, turn_deg_per_s=30.0)
    left = _left_axis(turning)
    turned = math.degrees(math.atan2(np.cross(left[0, :2], left[-1, :2]),
                                     left[0, :2] @ left[-1, :2]))
    assert abs(turned - 90.0) < 12.0  # 3 s at 30 deg/s, give or take the pelvis twist
    np.testing.assert_array_equal(walk_motion(40, seed=5), walk_motion(40, seed=5))
    assert np.abs(walk_motion(40, seed=5) - walk_motion(40, seed=6)).max() > 0.01


def test_camera_and_projection_known_answer():
    camera = look_at_camera((0.0, -5.0, 1.0), (0.0, 0.0, 1.0), focal_px=500.0,
                            image_size=(640, 480))
    rotation = camera["R_world_to_cam"]
    np.testing.assert_allclose(rotation @ rotation.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(rotation) == pytest.approx(1.0)
    np.testing.assert_allclose(camera["principal_point"], [319.5, 239.5])
    # the camera looks along +Y: world +X is image right, world +Z is image up (y down)
    points = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 1.0], [0.0, 0.0, 2.0], [1.0, 5.0, 2.0]])
    np.testing.assert_allclose(world_to_camera(points, camera),
                               [[0, 0, 5], [1, 0, 5], [0, -1, 5], [1, -1, 10]], atol=1e-12)
    # u = f x / z + cx, v = f y / z + cy
    np.testing.assert_allclose(project(points, camera),
                               [[319.5, 239.5], [419.5, 239.5], [319.5, 139.5], [369.5, 189.5]],
                               atol=1e-9)
    # 36 mm sensor: f_mm = 500 * 36 / 640
    assert camera["focal_mm"] == pytest.approx(28.125)
    assert project_camera(np.array([[0.2, 0.4, 2.0]]), camera)[0].tolist() == pytest.approx(
        [369.5, 339.5])


@pytest.fixture(scope="module")
def walk_case(tmp_path_factory):
    return render_case(tmp_path_factory.mktemp("walk"), n_frames=24, image_size=(320, 180), seed=3)


def test_case_folder_is_complete_and_readable(walk_case):
    case = walk_case
    markers = read_markers(case.markers_path)
    assert markers.image_size == (320, 180) and markers.frame == 1
    np.testing.assert_allclose(markers.xy, case.xy[0], atol=1e-3)
    source = open_video(case.clip_path)
    assert source.size == (320, 180) and source.frame_count == 24 and source.fps == 30.0
    gt = json.load(open(case.gt_path))
    assert gt["clip"] == "clip.mp4" and gt["image_size"] == [320, 180] and gt["fps"] == 30
    assert gt["frames"] == list(range(1, 25))
    cam = gt["camera"]
    for key in ("focal_px", "focal_mm", "sensor_width_mm", "principal_point", "R_world_to_cam",
                "t_world_to_cam", "world_up"):
        assert key in cam
    assert cam["focal_mm"] == pytest.approx(cam["focal_px"] * cam["sensor_width_mm"] / 320)
    R, t = np.array(cam["R_world_to_cam"]), np.array(cam["t_world_to_cam"])
    assert set(gt["joints"]) == set(JOINTS)
    for name in JOINTS:
        entry = gt["joints"][name]
        xyz_world, xyz_cam = np.array(entry["xyz_world"]), np.array(entry["xyz_cam"])
        xy = np.array(entry["xy"])
        assert xyz_world.shape == (24, 3) and xy.shape == (24, 2) and len(entry["visible"]) == 24
        np.testing.assert_allclose(xyz_cam, xyz_world @ R.T + t, atol=2e-5)
        # the pin-hole model: u = f X / Z + cx
        np.testing.assert_allclose(xy, cam["focal_px"] * xyz_cam[:, :2] / xyz_cam[:, 2:]
                                   + cam["principal_point"], atol=0.05)
        assert np.all((xy >= 0) & (xy <= [319, 179]))
    # most joint-frames are visible from a normal camera, but occlusion happens in a walk
    visible = np.array([gt["joints"][n]["visible"] for n in JOINTS])
    assert 0.6 < visible.mean() < 1.0
    # the ground truth scores perfectly against itself
    scores = score_2d(case.xy, case.xy, case.visible, range(16))
    assert scores["pck10"] == 1.0 and scores["lost"] == 0.0


def test_the_figure_is_drawn_where_the_ground_truth_says(walk_case):
    case = walk_case
    frames = [image.astype(np.int16) for _n, image, _v in
              render_frames(case.xyz_world, case.camera, seed=1, noise_sigma=0.0, lighting=0.0)]
    # with no noise and steady light only the figure (and its shadow) changes between frames
    changed = np.abs(frames[0] - frames[-1]).max(axis=2) > 12
    near_last = np.linalg.norm(case.xy[0][:, None] - case.xy[-1][None], axis=2).min(axis=1) > 15
    for j in np.flatnonzero(case.visible[0] & near_last):
        x, y = np.round(case.xy[0, j]).astype(int)
        assert changed[y, x], JOINTS[j]
    ys, xs = np.nonzero(changed)
    both = np.concatenate([case.xy[0], case.xy[-1]])
    figure_height = np.ptp(case.xy[0, :, 1])
    assert xs.min() > both[:, 0].min() - 0.4 * figure_height
    assert xs.max() < both[:, 0].max() + 0.4 * figure_height
    assert ys.min() > both[:, 1].min() - 0.2 * figure_height


def test_background_is_cluttered_and_frames_are_noisy(walk_case):
    source = open_video(walk_case.clip_path)
    image = source.read(1).astype(np.float64)
    # textured: strong local contrast everywhere, not a flat backdrop
    rows = np.abs(np.diff(image, axis=1)).mean()
    assert rows > 2.0 and image.std() > 20.0
    a, b = source.read(5).astype(np.float64), source.read(6).astype(np.float64)
    corner = (slice(0, 30), slice(0, 30))
    assert np.abs(a[corner] - b[corner]).mean() > 0.5  # sensor noise changes from frame to frame


def test_image_sequence_output_and_seeded_rendering(tmp_path):
    first = render_case(tmp_path / "a", motion="wave", n_frames=6, image_size=(160, 120), seed=9,
                        image_sequence=True)
    again = render_case(tmp_path / "b", motion="wave", n_frames=6, image_size=(160, 120), seed=9,
                        image_sequence=True)
    other = render_case(tmp_path / "c", motion="wave", n_frames=6, image_size=(160, 120), seed=10,
                        image_sequence=True)
    assert sorted(p.name for p in (tmp_path / "a" / "frames").iterdir()) == [
        f"{k:05d}.png" for k in range(1, 7)]
    assert json.load(open(first.gt_path))["clip"] == "frames"
    a, b, c = (open_video(case.clip_path) for case in (first, again, other))
    assert a.frame_count == 6 and a.size == (160, 120)
    np.testing.assert_array_equal(a.read(4), b.read(4))
    assert np.abs(a.read(4).astype(int) - c.read(4)).mean() > 5
    assert not [p for p in (tmp_path / "a").iterdir() if p.name.startswith(".")]


def test_profile_view_hides_the_far_side(tmp_path):
    xyz = wave_motion(8, seed=None, arm="left")
    # the person faces -Y with their left towards +X: a camera on +X sees their left profile
    camera = look_at_camera((4.0, 0.0, 1.0), (0.0, 0.0, 1.0), focal_px=300.0, image_size=(240, 240))
    case = render_case(tmp_path / "side", motion=xyz, camera=camera, image_size=(240, 240), seed=1)
    for name in ("shoulder_r", "hip_r", "knee_r"):
        assert not case.visible[:, J[name]].any(), name
    for name in ("shoulder_l", "hip_l", "knee_l", "ankle_l", "head_top", "neck"):
        assert case.visible[:, J[name]].all(), name


def test_render_case_options_and_errors(tmp_path):
    from core.errors import VidmocapError

    with pytest.raises(VidmocapError, match="synthetic motion 'dance': expected one of walk, wave"):
        render_case(tmp_path / "x", motion="dance")
    calls = []
    case = render_case(tmp_path / "noisy", motion="walk", n_frames=5, image_size=(160, 90), seed=4,
                       marker_noise_px=2.0, progress=lambda done, total: calls.append((done, total)))
    assert calls == [(k, 5) for k in range(1, 6)]
    offset = read_markers(case.markers_path).xy - case.xy[0]
    assert 0.2 < np.abs(offset).mean() < 5.0  # the artist's hand: about 2 px off
    # a camera behind the subject's back: the joints are behind the camera
    camera = look_at_camera((0.0, 3.0, 1.0), (0.0, 6.0, 1.0), focal_px=100.0, image_size=(80, 60))
    with pytest.raises(VidmocapError, match="joints behind the camera"):
        render_case(tmp_path / "behind", motion=wave_motion(3), camera=camera)


def test_a_pillar_hides_the_walker_for_a_while(tmp_path):
    plain = render_case(tmp_path / "plain", n_frames=40, image_size=(240, 135), seed=1)
    pillar = render_case(tmp_path / "pillar", n_frames=40, image_size=(240, 135), seed=1,
                         occluder=True)
    np.testing.assert_array_equal(plain.xy, pillar.xy)  # the same motion and camera
    hidden = plain.visible & ~pillar.visible
    assert not (pillar.visible & ~plain.visible).any()  # a pillar only ever hides
    per_frame = hidden.sum(axis=1)
    assert per_frame[:5].sum() == 0 and per_frame[-5:].sum() == 0
    assert per_frame.max() >= 5  # most of the body is behind it around mid-clip


def _angle_deg(a, b):
    """(F,) degrees between the vectors a and b (F, 3)."""
    cos = np.einsum("fi,fi->f", a, b) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1))
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


@pytest.mark.parametrize("seed", [None, 4])
def test_a_run_has_flight_phases_and_runs_like_a_run(seed):
    fps, n = 60.0, 180  # 3 s
    xyz = run_motion(n, fps=fps, seed=seed)
    ankle_floor = ANKLE_HEIGHT_UNIT * 1.75
    lowest = xyz[:, [J["ankle_l"], J["ankle_r"]], 2].min(axis=1)
    assert lowest.min() >= ankle_floor - 1e-9  # never through the floor
    flying = lowest > ankle_floor + 0.005
    on_floor = np.isclose(lowest, ankle_floor, atol=1e-9)
    # both feet off the floor for about a fifth of the time, in separate flights (2 per stride,
    # ~1.4 strides/s: about 8 in 3 s), and a foot on the floor for most of the rest
    assert 0.12 < flying.mean() < 0.35 and on_floor.mean() > 0.5
    flights = np.count_nonzero(np.diff(flying.astype(int)) == 1)
    assert 6 <= flights <= 10
    # during a flight the body falls freely: the pelvis's vertical acceleration is about -g
    z = xyz[:, J["pelvis"], 2]
    accel = (z[2:] - 2 * z[1:-1] + z[:-2]) * fps ** 2
    inner = flying[1:-1] & flying[:-2] & flying[2:]
    assert inner.any() and np.median(accel[inner]) == pytest.approx(-9.81, abs=1.0)
    # the pelvis bobs by 5-15 cm; it moves forward at 3 m/s
    assert 0.05 < np.ptp(z) < 0.15
    travelled = np.linalg.norm(xyz[-1, J["pelvis"], :2] - xyz[0, J["pelvis"], :2])
    assert travelled == pytest.approx(3.0 * (n - 1) / fps, rel=1e-9)
    # larger flexion than a walk: knees to ~100 deg in swing, elbows held near 85 deg
    walk = walk_motion(n, fps=fps, seed=seed)
    for side in ("l", "r"):
        def knee(x):
            return _angle_deg(x[:, J[f"knee_{side}"]] - x[:, J[f"hip_{side}"]],
                              x[:, J[f"ankle_{side}"]] - x[:, J[f"knee_{side}"]])

        def elbow(x):
            return _angle_deg(x[:, J[f"elbow_{side}"]] - x[:, J[f"shoulder_{side}"]],
                              x[:, J[f"wrist_{side}"]] - x[:, J[f"elbow_{side}"]])
        assert knee(xyz).max() > 85.0 and knee(xyz).max() > knee(walk).max() + 25.0
        assert 70.0 < np.median(elbow(xyz)) < 100.0 and elbow(walk).max() < 40.0
    # the trunk leans forward: the pelvis -> neck line tips towards the facing direction
    left = _left_axis(xyz)
    forward = np.cross(left, [0.0, 0.0, 1.0])
    trunk = xyz[:, J["neck"]] - xyz[:, J["pelvis"]]
    lean = np.degrees(np.arcsin(np.einsum("fi,fi->f", trunk, forward)
                                / np.linalg.norm(trunk, axis=1)))
    assert 4.0 < np.mean(lean) < 16.0


def test_a_panning_camera_follows_the_runner(tmp_path):
    case = render_case(tmp_path / "pan", motion="run", n_frames=16, image_size=(240, 135), seed=5,
                       pan=True)
    gt = json.load(open(case.gt_path))
    cam = gt["camera"]
    assert cam["moving"] is True
    rotations = np.array(cam["R_world_to_cam_per_frame"])
    translations = np.array(cam["t_world_to_cam_per_frame"])
    assert rotations.shape == (16, 3, 3) and translations.shape == (16, 3)
    np.testing.assert_allclose(cam["R_world_to_cam"], rotations[0])  # the header is frame 1's
    np.testing.assert_allclose(cam["t_world_to_cam"], translations[0])
    np.testing.assert_allclose(rotations @ rotations.transpose(0, 2, 1),
                               np.broadcast_to(np.eye(3), (16, 3, 3)), atol=1e-8)
    # a pan: the eye -R^T t stays put, the view turns about the vertical (no roll: x_cam level)
    eyes = -np.einsum("fji,fj->fi", rotations, translations)
    np.testing.assert_allclose(eyes, np.broadcast_to(eyes[0], eyes.shape), atol=1e-6)
    np.testing.assert_allclose(rotations[:, 0, 2], 0.0, atol=1e-9)
    yaw = np.degrees(np.arctan2(rotations[:, 2, 0], rotations[:, 2, 1]))
    assert abs(yaw[-1] - yaw[0]) > 10.0 and np.all(np.diff(yaw) * np.sign(yaw[-1] - yaw[0]) > 0)
    for name in JOINTS:
        entry = gt["joints"][name]
        xyz_world, xyz_cam = np.array(entry["xyz_world"]), np.array(entry["xyz_cam"])
        # every frame through its own camera: x_cam = R_k x_world + t_k, u = f X / Z + c
        np.testing.assert_allclose(xyz_cam, np.einsum("fij,fj->fi", rotations, xyz_world)
                                   + translations, atol=2e-5)
        np.testing.assert_allclose(np.array(entry["xy"]), cam["focal_px"] * xyz_cam[:, :2]
                                   / xyz_cam[:, 2:] + cam["principal_point"], atol=0.05)
    # the camera turns to face the pelvis: it stays on the image's centre column
    np.testing.assert_allclose(case.xy[:, J["pelvis"], 0], cam["principal_point"][0], atol=1e-6)
    # the room stays put in the world: frame 1 turned by the pan's homography matches frame 16
    # away from the runner
    images = [image for _n, image, _v in render_frames(case.xyz_world, case.camera, seed=6,
                                                       cameras=case.cameras, noise_sigma=0.0,
                                                       lighting=0.0)]
    k = np.array([[cam["focal_px"], 0, cam["principal_point"][0]],
                  [0, cam["focal_px"], cam["principal_point"][1]], [0, 0, 1.0]])
    homography = k @ rotations[-1] @ rotations[0].T @ np.linalg.inv(k)
    turned = cv2.warpPerspective(images[0], homography, (240, 135))
    inside = cv2.warpPerspective(np.full((135, 240), 255, np.uint8), homography, (240, 135)) == 255
    inside = cv2.erode(inside.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    for frame in (0, -1):
        x0, y0 = np.floor(case.xy[frame].min(axis=0)).astype(int) - 25
        x1, y1 = np.ceil(case.xy[frame].max(axis=0)).astype(int) + 25
        inside[max(0, y0):y1, max(0, x0):x1] = False
    assert inside.mean() > 0.2
    difference = np.abs(turned.astype(int) - images[-1]).mean(axis=2)[inside]
    unturned = np.abs(images[0].astype(int) - images[-1]).mean(axis=2)[inside]
    assert np.median(difference) < 4.0 and np.median(unturned) > 4 * np.median(difference)
