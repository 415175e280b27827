"""The artist's workflow with the bpy module (Blender 5.0.1): every operator on a generated clip.

One small synthetic walk (12 frames, 256 x 144, known camera) is rendered once per module; the
operators run on it as the scene's active clip (outside a Clip Editor, the buttons use that clip).
"""

import json

import numpy as np
import pytest

import bpy
import core.sample as synthetic

import vidmocap_addon  # noqa: E402
from core.io.formats import read_markers  # noqa: E402
from core.body import BONES, JOINTS  # noqa: E402
from vidmocap_addon import anim_compat, clip_data, pipeline, tracking  # noqa: E402

N_FRAMES = 12
SIZE = (256, 144)
REPROJECTION_PX = 3.0  # median distance between the posed armature's joints and the markers


@pytest.fixture(scope="module")
def case(tmp_path_factory):
    out = tmp_path_factory.mktemp("walk")
    synthetic.render_case(str(out), motion="walk", n_frames=N_FRAMES, image_size=SIZE, seed=3)
    gt = json.loads((out / "gt.json").read_text())
    return out, gt["camera"]


@pytest.fixture(scope="module")
def addon():
    vidmocap_addon.register()
    yield
    vidmocap_addon.unregister()


@pytest.fixture
def clip(case, addon):
    """A fresh file with the generated clip loaded as the scene's active clip, camera known."""
    folder, camera = case
    pipeline.reset_file()
    clip = pipeline.load_clip(str(folder / "clip.mp4"), "walk")
    bpy.context.scene.active_clip = clip
    bpy.context.scene.frame_set(1)
    clip.vidmocap.estimate_focal = False
    clip.tracking.camera.sensor_width = camera["sensor_width_mm"]
    clip.tracking.camera.focal_length = camera["focal_mm"]
    return clip


def _drag_markers_to_person(clip, folder):
    """What the artist does after Add Joint Markers: put every marker on its joint (frame 1)."""
    markers = read_markers(str(folder / "markers.json"))
    clip_data.place_markers(clip, markers.frame, markers.xy)
    return markers


def test_buttons_say_why_they_are_greyed_out(addon):
    pipeline.reset_file()
    bpy.context.scene.active_clip = None
    assert not bpy.ops.vidmocap.add_joint_markers.poll()
    assert not bpy.ops.vidmocap.track_joints.poll()
    assert not bpy.ops.vidmocap.build_skeleton.poll()


def test_buttons_are_greyed_out_on_a_clip_blender_cannot_decode(addon, tmp_path):
    """Blender opens any file as a clip (an undecodable one as 256 x 256 with no frames): the
    buttons say it cannot read the frames instead of laying markers on an empty clip."""
    pipeline.reset_file()
    bad = tmp_path / "bad.mp4"
    bad.write_bytes(bytes(range(256)) * 40)
    clip = bpy.data.movieclips.load(str(bad))
    assert tuple(clip.size) == (256, 256) and clip.frame_duration == 0
    bpy.context.scene.active_clip = clip
    assert not bpy.ops.vidmocap.add_joint_markers.poll()
    with pytest.raises(vidmocap_addon.core_access.vidmocap_error(), match="cannot read"):
        tracking.ClipTracking(clip)
    pipeline.reset_file()


def test_add_joint_markers_lays_out_a_stick_figure(clip):
    assert bpy.ops.vidmocap.add_joint_markers.poll()
    assert not bpy.ops.vidmocap.track_joints.poll()  # no joint tracks yet
    assert bpy.ops.vidmocap.add_joint_markers() == {'FINISHED'}
    tracks = clip_data.joint_tracks(clip)
    assert sorted(tracks) == sorted(JOINTS)
    xy = clip_data.read_tracks(clip).xy[0]
    w, h = SIZE
    assert np.all((xy[:, 0] > 0) & (xy[:, 0] < w) & (xy[:, 1] > 0) & (xy[:, 1] < h))
    # no two markers on top of each other, the head above the ankles, the person's left on the right
    gaps = np.linalg.norm(xy[:, None] - xy[None], axis=-1) + np.eye(len(JOINTS)) * 1e9
    assert gaps.min() > 2.0
    assert xy[JOINTS.index("head_top"), 1] < xy[JOINTS.index("ankle_l"), 1]
    assert xy[JOINTS.index("wrist_l"), 0] > xy[JOINTS.index("wrist_r"), 0]
    assert bpy.ops.vidmocap.track_joints.poll()
    assert not bpy.ops.vidmocap.build_skeleton.poll()  # markers on one frame only


def test_pixel_and_marker_coordinates_round_trip(rng):
    size = (640, 360)
    xy = rng.uniform(0, 300, size=(20, 2))
    back = clip_data.pixels_from_co(clip_data.co_from_pixels(xy, size), size)
    np.testing.assert_allclose(back, xy, atol=1e-9)
    # the centre of the top-left pixel is a half pixel in from Blender's bottom-left origin, y up
    np.testing.assert_allclose(clip_data.co_from_pixels([0.0, 0.0], size),
                               [0.5 / 640, 1 - 0.5 / 360])


def test_track_then_build_twice_keys_one_armature_every_frame(clip, case):
    folder, camera = case
    bpy.ops.vidmocap.add_joint_markers()
    _drag_markers_to_person(clip, folder)
    assert bpy.ops.vidmocap.track_joints() == {'FINISHED'}
    tracks = clip_data.read_tracks(clip)
    assert list(tracks.frames) == list(range(1, N_FRAMES + 1))
    assert tracks.confidence.shape == (N_FRAMES, 16)
    assert np.all(tracks.confidence[0] == 1.0)  # the artist's markers
    assert not any(m.is_keyed for m in clip.tracking.tracks["head_top"].markers if m.frame > 1)

    for _run in range(2):
        assert bpy.ops.vidmocap.build_skeleton() == {'FINISHED'}
    armatures = [o for o in bpy.data.objects if o.type == 'ARMATURE']
    assert [o.name for o in armatures] == ["VidMocap_walk"]
    assert [a.name for a in bpy.data.actions] == ["walk"]
    assert len(bpy.data.cameras) == 1 and len(bpy.data.meshes) == 1
    arm = armatures[0]
    assert sorted(b.name for b in arm.data.bones) == sorted(name for name, _h, _t in BONES)
    curves = anim_compat.fcurves(arm.animation_data.action)
    assert len(curves) == 3 + 4 * len(BONES)  # root location + a quaternion per bone
    for curve in curves:
        frames = [int(k.co[0]) for k in curve.keyframe_points]
        assert frames == list(range(1, N_FRAMES + 1)), curve.data_path
    scene = bpy.context.scene
    assert (scene.frame_start, scene.frame_end) == (1, N_FRAMES)
    assert scene.camera.name == "VidMocap_walk_camera"
    assert scene.camera.data.background_images[0].clip == clip
    body = bpy.data.objects["VidMocap_walk_body"]
    assert body.parent == arm and body.modifiers[0].object == arm


def test_posed_armature_lands_on_the_markers_through_the_solved_camera(clip, case):
    from bpy_extras.object_utils import world_to_camera_view
    folder, _camera = case
    bpy.ops.vidmocap.add_joint_markers()
    _drag_markers_to_person(clip, folder)
    bpy.ops.vidmocap.track_joints()
    bpy.ops.vidmocap.build_skeleton()
    scene = bpy.context.scene
    arm, cam = bpy.data.objects["VidMocap_walk"], scene.camera
    tails = {name: tail for name, _head, tail in BONES}
    errors = []
    for frame in range(1, N_FRAMES + 1):
        scene.frame_set(frame)
        for bone in arm.pose.bones:
            view = world_to_camera_view(scene, cam, arm.matrix_world @ bone.tail)
            marker = clip.tracking.tracks[tails[bone.name]].markers.find_frame(frame)
            errors.append(np.hypot((view.x - marker.co[0]) * SIZE[0],
                                   (view.y - marker.co[1]) * SIZE[1]))
    assert np.median(errors) < REPROJECTION_PX


def test_moved_marker_on_a_later_frame_is_a_keyframe_and_retracking_starts_there(clip, case):
    folder, _camera = case
    bpy.ops.vidmocap.add_joint_markers()
    _drag_markers_to_person(clip, folder)
    bpy.ops.vidmocap.track_joints()
    assert tracking.ClipTracking(clip).up_to_date  # nothing moved: nothing to do
    # the artist drags the left wrist on frame 7 (a moved marker becomes keyed in the Clip Editor)
    marker = clip.tracking.tracks["wrist_l"].markers.find_frame(7)
    marker.co = (marker.co[0] + 3.0 / SIZE[0], marker.co[1])
    marker.is_keyed = True
    target = clip_data.pixels_from_co(np.array(marker.co), SIZE)
    run = tracking.ClipTracking(clip)
    assert not run.up_to_date and run.first_clip_frame == 7
    before = clip_data.read_tracks(clip).xy[:6].copy()
    assert bpy.ops.vidmocap.track_joints() == {'FINISHED'}
    after = clip_data.read_tracks(clip)
    np.testing.assert_allclose(after.xy[:6], before, atol=1e-4)  # frames before 7 untouched
    np.testing.assert_allclose(after.xy[6, JOINTS.index("wrist_l")], target, atol=1e-3)
    assert clip.tracking.tracks["wrist_l"].markers.find_frame(7).is_keyed


def test_failures_are_reports_not_tracebacks(clip):
    bpy.ops.vidmocap.add_joint_markers()
    with pytest.raises(RuntimeError, match="Track Joints first"):  # the poll message
        bpy.ops.vidmocap.build_skeleton()
    # a stray marker lets the button run; it then reports why it cannot (no half-built result)
    clip.tracking.tracks["head_top"].markers.insert_frame(5, co=(0.5, 0.5))
    with pytest.raises(RuntimeError, match="fewer than two frames"):
        bpy.ops.vidmocap.build_skeleton()
    assert not [o for o in bpy.data.objects if o.type == 'ARMATURE']


def test_stopping_keeps_what_was_tracked_and_the_next_run_goes_on(clip, case):
    """What Esc does in the modal operator: finish() after some steps, then resume."""
    folder, _camera = case
    bpy.ops.vidmocap.add_joint_markers()
    _drag_markers_to_person(clip, folder)
    run = tracking.ClipTracking(clip)
    steps = run.steps()
    for _ in range(4):
        next(steps)
    frames, _disabled = run.finish()
    kept = clip_data.read_tracks(clip)
    assert 2 <= frames < N_FRAMES and len(kept.frames) == frames
    resumed = tracking.ClipTracking(clip)
    assert resumed.first_clip_frame == frames  # from the last frame tracked
    assert bpy.ops.vidmocap.track_joints() == {'FINISHED'}
    assert len(clip_data.read_tracks(clip).frames) == N_FRAMES


def _file_state():
    """What Build Skeleton may change: the file's data-blocks by name, the scene's camera and
    range, and every clip's camera focal length and estimate."""
    scene = bpy.context.scene
    blocks = {kind: sorted(b.name for b in getattr(bpy.data, kind))
              for kind in ("objects", "armatures", "actions", "meshes", "cameras", "materials",
                           "collections")}
    clips = {c.name: (c.tracking.camera.focal_length, c.vidmocap.estimated_focal_mm,
                      c.vidmocap.status) for c in bpy.data.movieclips}
    return blocks, clips, scene.camera, (scene.frame_start, scene.frame_end,
                                         scene.render.resolution_x, scene.render.fps)


def _wait_for(run, condition):
    """Step the run as the modal operator's timer does until ``condition(progress)`` or the
    worker ends; returns the progress seen last."""
    import time
    deadline = time.monotonic() + 120.0
    while run.running and not condition(run.progress) and time.monotonic() < deadline:
        time.sleep(0.002)
    return run.progress


@pytest.mark.parametrize("stop_in", ["estimating the focal length", "refining over the clip"])
def test_stopping_build_skeleton_leaves_the_file_as_it_was(clip, case, stop_in):
    """What Esc does in the modal Build Skeleton: the solve runs in a worker on a copy of the
    tracks and stops at its next progress report; nothing in the file changed, not even the
    estimated focal length, and a stopped run cannot be finished."""
    folder, _camera = case
    bpy.ops.vidmocap.add_joint_markers()
    _drag_markers_to_person(clip, folder)
    assert bpy.ops.vidmocap.track_joints() == {'FINISHED'}
    clip.vidmocap.estimate_focal = True
    before = _file_state()
    run = pipeline.SkeletonBuild(clip)
    run.start()
    seen = _wait_for(run, lambda progress: progress[2] == stop_in)
    run.stop()
    assert not run.running
    assert seen[2] == stop_in and 0 <= seen[0] < 100  # stopped inside that step
    assert run.skeleton is None  # the worker did not get to the end
    assert _file_state() == before
    with pytest.raises(vidmocap_addon.core_access.vidmocap_error(), match="stopped"):
        run.finish(bpy.context)
    assert _file_state() == before


def test_build_skeleton_in_a_worker_keys_the_armature_when_finished(clip, case):
    """The modal Build Skeleton's whole run: the worker's progress rises to 100 %, the file is
    untouched until finish(), which keys the armature on every frame and writes the focal
    length estimate, as the blocking button does."""
    folder, _camera = case
    bpy.ops.vidmocap.add_joint_markers()
    _drag_markers_to_person(clip, folder)
    assert bpy.ops.vidmocap.track_joints() == {'FINISHED'}
    clip.vidmocap.estimate_focal = True
    before = _file_state()
    run = pipeline.SkeletonBuild(clip)
    run.start()
    seen = []
    while run.running:
        seen.append(run.progress[0])
        _wait_for(run, lambda progress, last=seen[-1]: progress[0] != last)
    assert run.progress == (100, 100, "done") and seen == sorted(seen)
    assert _file_state() == before
    arm, skeleton = run.finish(bpy.context)
    assert arm.name == "VidMocap_walk" and len(skeleton.frames) == N_FRAMES
    for curve in anim_compat.fcurves(arm.animation_data.action):
        assert [int(k.co[0]) for k in curve.keyframe_points] == list(range(1, N_FRAMES + 1))
    assert clip.vidmocap.estimated_focal_mm > 0
    assert clip.tracking.camera.focal_length == pytest.approx(clip.vidmocap.estimated_focal_mm)
    blocking = _keyed_joints(arm, range(1, N_FRAMES + 1))
    assert bpy.ops.vidmocap.build_skeleton() == {'FINISHED'}  # the button without a window
    assert np.allclose(_keyed_joints(arm, range(1, N_FRAMES + 1)), blocking, atol=1e-9)


def test_a_clip_starting_later_in_the_scene_keys_scene_frames(clip, case):
    folder, _camera = case
    clip.frame_start = 5
    bpy.context.scene.frame_set(5)  # the clip's first frame
    bpy.ops.vidmocap.add_joint_markers()
    assert clip.tracking.tracks["pelvis"].markers[0].frame == 1  # markers count clip frames
    _drag_markers_to_person(clip, folder)
    bpy.ops.vidmocap.track_joints()
    bpy.ops.vidmocap.build_skeleton()
    curve = anim_compat.fcurves(bpy.data.actions["walk"])[0]
    assert [int(k.co[0]) for k in curve.keyframe_points] == list(range(5, 5 + N_FRAMES))
    scene = bpy.context.scene
    assert (scene.frame_start, scene.frame_end) == (5, 4 + N_FRAMES)


def _keyed_joints(arm, frames):
    """(F, 16, 3) world joints of the keyed armature (its bones' heads and tails) on frames."""
    from core.body import JOINT_INDEX
    scene = bpy.context.scene
    out = np.zeros((len(frames), len(JOINTS), 3))
    for i, frame in enumerate(frames):
        scene.frame_set(int(frame))
        world = np.array(arm.matrix_world)
        for name, head, tail in BONES:
            pose_bone = arm.pose.bones[name]
            for joint, point in ((head, pose_bone.head), (tail, pose_bone.tail)):
                out[i, JOINT_INDEX[joint]] = world[:3, :3] @ np.array(point) + world[:3, 3]
    return out


# the keyed armature against the joints it was built from: its bone lengths are fixed, the
# solve's vary a little from frame to frame (1.4 mm measured)
KEYED_M = 0.002
LEG_JOINTS = ("knee_l", "ankle_l", "knee_r", "ankle_r")


def test_build_skeleton_cleans_foot_contact_and_off_keys_the_raw_solve(clip, case):
    """Foot Contact on keys core.retarget.foot_contact.clean_foot_contact of the solve's world joints:
    knees and ankles move, every other joint is keyed exactly as with it off; off keys the raw
    solve."""
    from core.retarget.foot_contact import clean_foot_contact
    from vidmocap_addon import armature
    folder, _camera = case
    bpy.ops.vidmocap.add_joint_markers()
    _drag_markers_to_person(clip, folder)
    # the paper's tracker: the tolerance below is measured on its tracks (the fused tracker's
    # differ from frame to frame a little more, 2.1 mm); this test is about the keying
    clip.vidmocap.use_detector = False
    bpy.ops.vidmocap.track_joints()
    assert clip.vidmocap.foot_contact  # on by default
    raw = armature.world_joints(pipeline.solve_clip(clip))
    cleaned = clean_foot_contact(raw, clip.fps).joints
    frames = range(1, N_FRAMES + 1)
    keyed = {}
    for on in (False, True):
        clip.vidmocap.foot_contact = on
        assert bpy.ops.vidmocap.build_skeleton() == {'FINISHED'}
        keyed[on] = _keyed_joints(bpy.data.objects["VidMocap_walk"], frames)
    np.testing.assert_allclose(keyed[False], raw, atol=KEYED_M)
    np.testing.assert_allclose(keyed[True], cleaned, atol=KEYED_M)
    assert np.abs(cleaned - raw).max() > 3 * KEYED_M  # the clean-up changed the legs
    rest = [JOINTS.index(j) for j in JOINTS if j not in LEG_JOINTS]
    np.testing.assert_allclose(keyed[True][:, rest], keyed[False][:, rest], atol=1e-6)
    assert [a.name for a in bpy.data.actions] == ["walk"]


@pytest.mark.parametrize("noise_m, bound_m", [(0.0, 0.001), (0.003, 0.005)])
def test_keyed_armature_feet_stay_planted(clip, noise_m, bound_m):
    """A walk whose stance feet slide 3 cm a step (tests/test_foot_contact._planted_walk, plus
    seeded ankle noise), keyed the way Build Skeleton keys it: planted-foot drift of the keyed
    armature below docs/retarget.md's bounds (1 mm; 5 mm with 3 mm noise)."""
    from core.retarget.foot_contact import contact_drift
    from core.io.formats import Skeleton3D
    from test_foot_contact import _planted_walk
    from vidmocap_addon import armature
    walk, stance = _planted_walk(np.random.default_rng(5), slide_m=0.03, noise_m=noise_m)
    frames = np.arange(1, len(walk) + 1)
    # world = camera space here: the cleaned joints go back through the same world frame
    skeleton = Skeleton3D(frames=frames, xyz=walk, focal_px=300.0,
                          principal_point=np.array([127.5, 71.5]),
                          extra={"world": {"R_cam_to_world": np.eye(3).tolist(),
                                           "t_cam_to_world": [0.0, 0.0, 0.0]}})
    ankles = [JOINTS.index("ankle_l"), JOINTS.index("ankle_r")]
    drift = {}
    for on in (False, True):
        keyed_skeleton = pipeline.clean_feet(skeleton, 30.0) if on else skeleton
        arm = armature.build(bpy.context, clip, keyed_skeleton, height_m=1.75)
        drift[on] = contact_drift(_keyed_joints(arm, frames)[:, ankles], stance).max()
    print(f"keyed planted-foot drift, noise {noise_m * 1000:.0f} mm: "
          f"{drift[False] * 1000:.1f} mm -> {drift[True] * 1000:.2f} mm")
    assert drift[False] > 0.02 and drift[True] < bound_m


def test_the_clip_settings_choose_the_detector(clip):
    from vidmocap_addon.tracking import _detector
    settings = clip.vidmocap
    assert settings.use_detector and not settings.fast_tracking   # the defaults: every frame
    assert _detector(settings) == "on"
    try:
        settings.fast_tracking = True
        assert _detector(settings) == "fast"
        settings.use_detector = False
        assert _detector(settings) == "off"
    finally:
        settings.use_detector, settings.fast_tracking = True, False
