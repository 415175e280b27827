"""Benchmark cases the project makes itself where the bench's clips cannot ask a question.

    make_all(folder) -> [case folder, ...]       (each made once, then reused)

- ``two-people``: three people, the marked one not the largest. The marked person walks across
  the room far from the camera; a nearer, larger person walks the other way and passes in front
  of them mid-clip; a third, between the two in distance, stands and waves. A tracker that follows
  whoever is largest, or that jumps to the person passing in front, loses the marked one.
  Rendered with core.sample.render's figure and room (the OpenCV renderer of the project's
  tests), every figure into one depth buffer, so the people hide each other correctly and the
  ground truth's visibility flags record it. gt.json is the marked person's.
- ``passers-by``: the marked person walks across the room; a person of about their size in the
  image (shorter, a little nearer) passes in front the other way, and a third behind. Size
  cannot tell who is who here; only the look (the clothes) and the motion can.
- ``pass-in-front``, ``near-crossing``, ``waver-passed``, ``two-crossings``: more crossings
  (``crossing_motions``), other sizes, distances, motions and clothes.
- ``bend-over``: a person bends over to scoop from the floor and stands up again, twice (the hips
  flex to 70 degrees, the spine 25 more, the knees give, the arms hang and reach); the trunk is
  near-horizontal at the bottom.
- ``bow``, ``bow-side``: a bow, twice (the hips flex to 80 degrees with the legs near
  straight, the spine 15 more, the arms hanging), facing the camera and seen from the side;
  ``scoop-left``: the bend-over's motion turned away to the left. A trunk bent towards the
  camera foreshortens the key triangle's rise; seen end-on it leaves no planar torso pose.
- ``arms-raised``: a person raises both arms above the head and lowers them again, twice.
- ``cartwheel``: cartwheels in a star, one turn a second, rolling sideways: the body turns
  right round in the image plane, upside down on every turn.
- ``crawl``, ``crawl-side``: crawling on hands and knees towards the camera (the trunk seen
  end-on, the legs behind it) and seen from the side (the trunk level across the image).
  The actor never stands: the head top is under half the stature above the floor.
  The bends, arms-raised, cartwheel and the crawls are held-out-like motions the bench's renders
  lack; procedural motions (core.sample.motion's forward kinematics, constant bone lengths)
  rendered by ``core.sample.render.render_case``.

Cases are written into ``folder`` (the benchmark's work folder), never into the repository.
"""

import json
import math
import os

import cv2
import numpy as np

from core.io.formats import Markers, write_markers
from core.body import JOINT_INDEX, JOINTS
from core.sample.camera import look_at_camera, project_camera, world_to_camera
from core.sample.motion import (_stand_on_floor, forward_kinematics, rot_x, rot_y, walk_motion,
                                   wave_motion)
from core.body import REST_POSE_UNIT
from core.sample import render

FRAMES = 90
FPS = 30.0
SIZE = (640, 360)
SEED = 12


def _walker(n, start_x, depth_y, direction, seed, height_m):
    """A walk along world +X (direction +1) or -X (-1), starting at (start_x, depth_y)."""
    for heading in (90.0, -90.0):
        xyz = walk_motion(n, fps=FPS, height_m=height_m, start_xy=(start_x, depth_y),
                          heading_deg=heading, seed=seed)
        pelvis = xyz[:, JOINT_INDEX["pelvis"]]
        if np.sign(pelvis[-1, 0] - pelvis[0, 0]) == direction:
            return xyz
    raise RuntimeError("walk_motion: no heading walks along X")


def two_people_motions():
    """(marked (F, 16, 3), [others (F, 16, 3) ...], heights) in world metres (Z up)."""
    marked = _walker(FRAMES, -1.6, 4.0, +1, SEED, 1.70)
    near = _walker(FRAMES, 1.7, 0.8, -1, SEED + 1, 1.80)
    waver = wave_motion(FRAMES, fps=FPS, height_m=1.75, arm="left", start_xy=(1.9, 2.4),
                        heading_deg=20.0, seed=SEED + 2)
    return marked, [near, waver], [1.70, 1.80, 1.75]


def passers_by_motions():
    """As ``two_people_motions``: the marked person walks across; one person of about their
    size in the image (shorter, a little nearer) passes in front the other way, a third
    passes behind."""
    marked = _walker(FRAMES, 1.5, 3.0, -1, SEED + 3, 1.75)
    front = _walker(FRAMES, -1.6, 2.2, +1, SEED + 4, 1.65)
    behind = _walker(FRAMES, -2.2, 5.5, +1, SEED + 5, 1.80)
    return marked, [front, behind], [1.75, 1.65, 1.80]


def crossing_motions():
    """More people crossing, each a layout as ``two_people_motions`` (the first marked), keyed
    by case name: someone a little larger passes in front the other way (pass-in-front); the
    marked one is the nearest of three, and a smaller one passes nearer still (near-crossing);
    the marked one stands and waves while someone walks in front (waver-passed); the marked one
    first walks in front of a waving person, then someone passes in front of them
    (two-crossings)."""
    return {
        "pass-in-front": (_walker(FRAMES, -1.6, 3.5, +1, 40, 1.70),
                          [_walker(FRAMES, 1.8, 2.5, -1, 41, 1.75),
                           _walker(FRAMES, 2.0, 6.0, -1, 42, 1.80)], [1.70, 1.75, 1.80]),
        "near-crossing": (_walker(FRAMES, 1.4, 2.6, -1, 50, 1.80),
                          [_walker(FRAMES, -1.5, 1.9, +1, 51, 1.65),
                           _walker(FRAMES, -2.0, 4.5, +1, 52, 1.75)], [1.80, 1.65, 1.75]),
        "waver-passed": (wave_motion(FRAMES, fps=FPS, height_m=1.72, arm="right",
                                     start_xy=(0.2, 3.0), heading_deg=-10.0, seed=60),
                         [_walker(FRAMES, -1.8, 1.8, +1, 61, 1.70),
                          _walker(FRAMES, 2.0, 5.0, -1, 62, 1.80)], [1.72, 1.70, 1.80]),
        "two-crossings": (_walker(FRAMES, -1.5, 4.5, +1, 70, 1.75),
                          [_walker(FRAMES, 1.6, 3.6, -1, 71, 1.72),
                           wave_motion(FRAMES, fps=FPS, height_m=1.75, arm="left",
                                       start_xy=(-1.0, 6.0), heading_deg=15.0, seed=72)],
                          [1.75, 1.72, 1.75]),
    }


def _crossing(name, seed):
    def make(out_dir):
        return _make_crowd(out_dir, crossing_motions()[name], seed,
                           f"{name}: people crossing, the marked one is the first")
    return make


def make_two_people(out_dir):
    """Render the two-people case into ``out_dir`` (clip.mp4, markers.json, gt.json)."""
    return _make_crowd(out_dir, two_people_motions(), SEED,
                       "two people: the far walker is marked")


def make_passers_by(out_dir):
    """Render the passers-by case into ``out_dir`` (clip.mp4, markers.json, gt.json)."""
    return _make_crowd(out_dir, passers_by_motions(), SEED + 3,
                       "passers-by: a person of the marked one's size passes in front")


def _make_crowd(out_dir, motions, seed, description):
    """Render people (``two_people_motions``' layout; the first is marked) into ``out_dir``."""
    rng = np.random.default_rng(seed)
    marked, others, heights = motions
    people = [marked] + others
    w, h = SIZE
    camera = look_at_camera((0.0, -4.5, 1.5), (0.0, 3.0, 0.9), focal_px=35.0 / 36.0 * w,
                            image_size=SIZE)
    eye = np.array([0.0, -4.5, 1.5])
    textures = [render._materials(rng) for _ in people]
    room = render._render_room(camera, rng, wall_distance=12.0, subject_distance=8.5,
                               clutter_radius=2.0)
    noise = rng.normal(0.0, 1.0, (h + 32, w + 32, 3)).astype(np.float32)
    radii = render._joint_radii(heights[0])
    xyz_cam = np.stack([world_to_camera(frame, camera) for frame in marked])
    xy = project_camera(xyz_cam, camera)
    visible = np.zeros((FRAMES, len(JOINTS)), bool)
    os.makedirs(out_dir, exist_ok=True)
    partial = os.path.join(out_dir, ".clip.mp4")
    writer = cv2.VideoWriter(partial, cv2.VideoWriter_fourcc(*"mp4v"), FPS, SIZE)
    # far people first for the shadows; the depth buffer orders the figures themselves
    order = sorted(range(len(people)), key=lambda i: -np.linalg.norm(people[i][0, 3] - eye))
    for k in range(FRAMES):
        # brightness gain g(t) = 1 + 0.08 sin(2 pi t / 3 s)
        gain = 1.0 + 0.08 * math.sin(2 * math.pi * k / (FPS * 3.0))
        image = room * gain
        zbuf = np.full((h, w), np.inf, dtype=np.float32)
        for i in order:
            render._draw_shadow(image, people[i][k], camera, heights[i])
        for i in order:
            points = render._part_segments(people[i][k:k + 1], heights[i])
            points_cam = {name: world_to_camera(p[0], camera) for name, p in points.items()}
            render._render_figure(image, zbuf, points_cam, camera, textures[i], heights[i], gain)
        visible[k] = render._visibility(zbuf, xy[k], xyz_cam[k], radii)
        dy, dx = rng.integers(0, 32, 2)
        image += 3.0 * noise[dy:dy + h, dx:dx + w]
        writer.write(np.clip(image + 0.5, 0, 255).astype(np.uint8))
    writer.release()
    write_markers(os.path.join(out_dir, "markers.json"),
                  Markers(image_size=SIZE, frame=1, xy=xy[0]))
    case = render.SyntheticCase(folder=out_dir, clip_path=os.path.join(out_dir, "clip.mp4"),
                                markers_path=os.path.join(out_dir, "markers.json"),
                                gt_path=os.path.join(out_dir, "gt.json"), camera=camera,
                                frames=np.arange(1, FRAMES + 1, dtype=np.int64), xy=xy,
                                visible=visible, xyz_cam=xyz_cam, xyz_world=marked,
                                image_size=SIZE, fps=FPS, cameras=None)
    gt = render._gt_json(case, FPS, SIZE, "clip.mp4", description)
    with open(case.gt_path + ".tmp", "w", encoding="utf-8") as f:
        json.dump(gt, f, separators=(",", ":"))
    os.replace(partial, case.clip_path)
    os.replace(case.gt_path + ".tmp", case.gt_path)
    return out_dir


def _standing(rot, n, height_m, heading_deg):
    """World joints (n, 16, 3) of local rotations ``rot`` on a root standing at the origin."""
    root = np.zeros((n, 3))
    root[:, 2] = REST_POSE_UNIT["pelvis"][2] * height_m
    heading = np.full(n, math.radians(heading_deg))
    return _stand_on_floor(forward_kinematics(rot, root, heading, height_m=height_m), height_m)


def _bend_motion(n, height_m, heading_deg, *, hips_deg, spine_deg, knees_deg, head_deg,
                 arm_hang, arm_reach_deg, forearm_deg):
    """Bending over and standing up, twice in 6 s: (n, 16, 3) world metres.

    s(t) = (1 - cos(2 pi t / T)) / 2, T = 3 s: the share of the full bend at time t. At the
    bottom the hips flex ``hips_deg`` and the spine ``spine_deg`` more, the knees give
    ``knees_deg`` (the thighs turned back against the hips' flexion stay near vertical), the
    head lifts ``head_deg``; the upper arms hang ``arm_hang`` of the way against the trunk's
    bend and reach ``arm_reach_deg`` forwards, the elbows bend ``forearm_deg``."""
    t = np.arange(n) / FPS
    s = 0.5 - 0.5 * np.cos(2.0 * math.pi * t / 3.0)
    hips, spine, knees = (np.radians(v) * s for v in (hips_deg, spine_deg, knees_deg))
    rot = {"pelvis": rot_x(hips), "spine": rot_x(spine), "head": rot_x(-np.radians(head_deg) * s)}
    for side in ("l", "r"):
        rot[f"thigh_{side}"] = rot_x(-hips - 0.5 * knees)
        rot[f"shin_{side}"] = rot_x(knees)
        rot[f"upper_arm_{side}"] = rot_x(-arm_hang * (hips + spine) - np.radians(arm_reach_deg) * s)
        rot[f"forearm_{side}"] = rot_x(-np.radians(forearm_deg) * s)
    return _standing(rot, n, height_m, heading_deg)


def bend_over_motion(n=FRAMES, *, height_m=1.75, heading_deg=25.0):
    """Bending over to scoop and standing up, twice in 6 s (_bend_motion): the hips to 70
    degrees, the spine 25 more, the knees 30, the arms hanging and reaching forwards."""
    return _bend_motion(n, height_m, heading_deg, hips_deg=70.0, spine_deg=25.0, knees_deg=30.0,
                        head_deg=25.0, arm_hang=1.0, arm_reach_deg=15.0, forearm_deg=20.0)


def bow_motion(n=FRAMES, *, height_m=1.75, heading_deg=-10.0):
    """A bow and standing up, twice in 6 s (_bend_motion): the hips to 80 degrees on near-straight
    legs (the knees give 8), the spine 15 more, the head up 10, the arms hanging about halfway."""
    return _bend_motion(n, height_m, heading_deg, hips_deg=80.0, spine_deg=15.0, knees_deg=8.0,
                        head_deg=10.0, arm_hang=0.6, arm_reach_deg=0.0, forearm_deg=10.0)


def arms_raised_motion(n=FRAMES, *, height_m=1.75, heading_deg=-15.0):
    """Both arms raised sideways above the head and lowered, twice in 6 s: (n, 16, 3) metres."""
    t = np.arange(n) / FPS
    s = 0.5 - 0.5 * np.cos(2.0 * math.pi * t / 3.0)
    sway = np.sin(2.0 * math.pi * 0.4 * t)
    out = {"l": 1.0, "r": -1.0}  # abduction sign per side, as core.sample.motion's wave
    rot = {"spine": rot_x(np.radians(-4.0) * s), "head": rot_x(np.radians(-10.0) * s)}
    for side in ("l", "r"):
        rot[f"upper_arm_{side}"] = rot_y(-out[side] * np.radians(165.0) * s) @ rot_x(
            -np.radians(8.0))
        rot[f"forearm_{side}"] = rot_y(-out[side] * np.radians(12.0) * s)
        rot[f"thigh_{side}"] = rot_y(-out[side] * np.radians(4.0) + np.radians(2.0) * sway)
        rot[f"shin_{side}"] = rot_x(np.radians(4.0))
    return _standing(rot, n, height_m, heading_deg)


# the share of a rolling wheel's travel a cartwheel covers (``cartwheel_motion``)
CARTWHEEL_ROLL = 0.3


def cartwheel_motion(n=FRAMES, *, height_m=1.70, period_s=1.0, heading_deg=-20.0):
    """Cartwheels: the body in a star (arms raised to a V, legs apart) turning about its own
    front-to-back axis, one turn every ``period_s``, rolling sideways along the floor with a
    hand or a foot on it: (n, 16, 3) world metres.

    phi(t) = 2 pi t / period_s; the pelvis travels ROLL x phi(t) x the star's radius sideways
    (hands and feet land nearer together than a rolling wheel's spokes would), and each frame is
    lifted so that its lowest wrist or ankle touches the floor."""
    t = np.arange(n) / FPS
    phi = 2.0 * math.pi * t / period_s
    # a breath of bend at the knees and elbows, as a gymnast's star is not rigid
    bend = np.radians(6.0) * (1.0 + np.sin(phi))
    rot = {"pelvis": rot_y(-phi)}
    out = {"l": 1.0, "r": -1.0}
    for side in ("l", "r"):
        rot[f"upper_arm_{side}"] = rot_y(-out[side] * np.radians(135.0)) @ rot_x(bend * 0.5)
        rot[f"forearm_{side}"] = rot_x(-bend)
        rot[f"thigh_{side}"] = rot_y(-out[side] * np.radians(35.0)) @ rot_x(-bend * 0.5)
        rot[f"shin_{side}"] = rot_x(bend)
    root = np.zeros((n, 3))
    heading = np.full(n, math.radians(heading_deg))
    xyz = forward_kinematics(rot, root, heading, height_m=height_m)
    ends = [JOINT_INDEX[j] for j in ("wrist_l", "wrist_r", "ankle_l", "ankle_r")]
    radius = float(np.median(np.linalg.norm(xyz[:, ends] - xyz[:, [JOINT_INDEX["pelvis"]]],
                                            axis=2)))
    # rolling: x = ROLL r phi along the body's own left-right line, then onto the floor
    across = np.array([math.cos(math.radians(heading_deg)), math.sin(math.radians(heading_deg)),
                       0.0])
    travel = CARTWHEEL_ROLL * radius * phi
    xyz = xyz + travel[:, None, None] * across - 0.5 * travel[-1] * across
    xyz[:, :, 2] += 0.05 * height_m - xyz[:, ends, 2].min(axis=1)[:, None]
    return xyz


# a crawl's cycle (s): each diagonal pair (a hand with the other side's knee) steps once in it
CRAWL_PERIOD_S = 1.4


def crawl_motion(n=FRAMES, *, height_m=1.75, heading_deg=70.0, speed_mps=0.3):
    """Crawling on hands and knees: the trunk near level (the shoulders above the hips by as much
    as the arms are longer than the thighs), the thighs and the arms near vertical, the shins on
    the floor behind, the head raised to look ahead; the diagonal pairs (left arm with right leg)
    swing forwards and back in turn, once each per CRAWL_PERIOD_S, while the body travels
    forwards at ``speed_mps``: (n, 16, 3) world metres.

    phi(t) = 2 pi t / CRAWL_PERIOD_S; a limb swings +-18 degrees about its support angle,
    sin(phi) for the left arm and the right leg, -sin(phi) for the others; each frame is lifted
    so that its lowest knee or wrist rests on the floor."""
    t = np.arange(n) / FPS
    phi = 2.0 * math.pi * t / CRAWL_PERIOD_S
    swing = np.radians(18.0)
    trunk = np.radians(74.0)
    spine = np.radians(4.0)
    rot = {"pelvis": rot_x(np.full(n, trunk)), "spine": rot_x(np.full(n, spine)),
           "head": rot_x(np.full(n, -np.radians(45.0)))}
    for side, sign in (("l", 1.0), ("r", -1.0)):
        arm, leg = sign * np.sin(phi), -sign * np.sin(phi)
        rot[f"upper_arm_{side}"] = rot_x(-(trunk + spine) - swing * arm)
        rot[f"forearm_{side}"] = rot_x(np.radians(8.0) * (1.0 + arm) * 0.5)
        rot[f"thigh_{side}"] = rot_x(-trunk + np.radians(4.0) - swing * leg)
        rot[f"shin_{side}"] = rot_x(np.full(n, np.radians(92.0)) + swing * leg)
    heading = math.radians(heading_deg)
    forward = np.array([math.sin(heading), -math.cos(heading), 0.0])
    root = (speed_mps * t - 0.5 * speed_mps * t[-1])[:, None] * forward
    xyz = forward_kinematics(rot, root, np.full(n, heading), height_m=height_m)
    rests = [JOINT_INDEX[j] for j in ("wrist_l", "wrist_r", "knee_l", "knee_r")]
    xyz[:, :, 2] += 0.03 * height_m - xyz[:, rests, 2].min(axis=1)[:, None]
    return xyz


def _procedural(motion, seed):
    def make(out_dir):
        render.render_case(out_dir, motion=motion(), image_size=SIZE, seed=seed, fps=FPS)
        return out_dir
    return make


def _side_view(motion, seed, *, distance_m=3.4, eye_height_m=1.2):
    """A case of ``motion`` seen from the subject's left side: the camera level-ish, looking at
    the pelvis's mean place from ``distance_m`` along the first frame's hip line."""
    def make(out_dir):
        xyz = motion()
        pelvis = xyz[:, JOINT_INDEX["pelvis"]].mean(axis=0)
        left = xyz[0, JOINT_INDEX["hip_l"]] - xyz[0, JOINT_INDEX["hip_r"]]
        left = np.array([left[0], left[1], 0.0]) / np.hypot(left[0], left[1])
        eye = pelvis + distance_m * left
        eye[2] = eye_height_m
        camera = look_at_camera(eye, (pelvis[0], pelvis[1], 0.5 * pelvis[2]),
                                focal_px=35.0 / 36.0 * SIZE[0], image_size=SIZE)
        render.render_case(out_dir, motion=xyz, camera=camera, seed=seed, fps=FPS)
        return out_dir
    return make


MADE = {"two-people": make_two_people, "passers-by": make_passers_by,
        "pass-in-front": _crossing("pass-in-front", 40),
        "near-crossing": _crossing("near-crossing", 50),
        "waver-passed": _crossing("waver-passed", 60),
        "two-crossings": _crossing("two-crossings", 70),
        "bend-over": _procedural(bend_over_motion, 13),
        "bow": _procedural(bow_motion, 21),
        "bow-side": _procedural(lambda: bow_motion(heading_deg=80.0), 22),
        "scoop-left": _procedural(lambda: bend_over_motion(heading_deg=-40.0), 23),
        "arms-raised": _procedural(arms_raised_motion, 14),
        "cartwheel": _procedural(cartwheel_motion, 16),
        "crawl": _procedural(crawl_motion, 17),
        "crawl-side": _side_view(crawl_motion, 18)}


def make_all(folder, *, log=None):
    """Every made case under ``folder``, rendered where it is not there yet; their folders."""
    out = []
    for name, make in MADE.items():
        case_dir = os.path.join(folder, name)
        if not os.path.exists(os.path.join(case_dir, "gt.json")):
            if log:
                log(f"rendering the made case {name} into {case_dir}")
            make(case_dir)
        out.append(case_dir)
    return out
