"""An OpenCV renderer of synthetic test clips: a textured figure before a cluttered room.

``render_case`` writes a case folder in the benchmark's own format (../shared/bench/README.md):
clip.mp4 (or frames/00001.png ...), markers.json (the frame-one joints) and gt.json (2D joints,
visibility, 3D joints in camera and world space, the camera).

The figure is a set of tapered capsules around the bones (trunk, head, limbs, hands, feet), each
with its own seeded procedural texture in realistic clothing colours, mapped in the part's own
(along, around) coordinates so the texture moves with the limb. Parts are composited with a depth
buffer (the capsule's front surface), which also gives each joint's visibility. The room (a
textured floor and wall with posters, and boxes on the floor) is ray-cast once per case; frames
get sensor noise and a slow change of lighting.
"""

import json
import math
import os
import shutil
import tempfile
from dataclasses import dataclass

import cv2
import numpy as np

from ..errors import VidmocapError
from ..io.formats import Markers, Tracks, write_markers
from ..body import JOINT_INDEX, JOINTS
from .camera import (camera_to_json, look_at_camera, panning_cameras, project_camera,
                               world_to_camera)
from .motion import MOTIONS

# Realistic clothing and skin colours, BGR.
SHIRT_COLOURS = ((120, 60, 30), (40, 40, 170), (60, 120, 50), (150, 150, 150), (40, 150, 200),
                 (190, 130, 80), (60, 60, 60), (200, 210, 215), (90, 50, 120))
TROUSER_COLOURS = ((130, 80, 40), (70, 110, 150), (40, 40, 40), (110, 110, 110), (40, 70, 100),
                   (150, 100, 60))
SKIN_COLOURS = ((150, 180, 230), (120, 150, 200), (90, 120, 170), (60, 80, 120), (170, 195, 235))
HAIR_COLOURS = ((20, 25, 30), (30, 50, 80), (60, 110, 160), (50, 50, 50))
SHOE_COLOURS = ((30, 30, 30), (40, 60, 90), (200, 200, 200), (60, 40, 30))

# Body parts: (name, head joint or point, tail joint or point, radius at head, radius at tail,
# material). Radii are metres for a person of 1.75 m. Points that are not joints are built in
# ``_part_segments``.
PARTS = (
    ("torso_l", "waist_l", "upper_chest_l", 0.105, 0.115, "shirt"),
    ("torso_r", "waist_r", "upper_chest_r", 0.105, 0.115, "shirt"),
    ("shoulders", "shoulder_l", "shoulder_r", 0.070, 0.070, "shirt"),
    ("hips", "hip_l", "hip_r", 0.088, 0.088, "trousers"),
    ("neck", "neck_base", "neck", 0.050, 0.048, "skin"),
    ("head", "head_low", "head_high", 0.095, 0.092, "head"),
    ("upper_arm_l", "shoulder_l", "elbow_l", 0.052, 0.042, "shirt"),
    ("upper_arm_r", "shoulder_r", "elbow_r", 0.052, 0.042, "shirt"),
    ("forearm_l", "elbow_l", "wrist_l", 0.040, 0.031, "shirt"),
    ("forearm_r", "elbow_r", "wrist_r", 0.040, 0.031, "shirt"),
    ("hand_l", "wrist_l", "hand_tip_l", 0.032, 0.030, "skin"),
    ("hand_r", "wrist_r", "hand_tip_r", 0.032, 0.030, "skin"),
    ("thigh_l", "hip_l", "knee_l", 0.082, 0.058, "trousers"),
    ("thigh_r", "hip_r", "knee_r", 0.082, 0.058, "trousers"),
    ("shin_l", "knee_l", "ankle_l", 0.055, 0.040, "trousers"),
    ("shin_r", "knee_r", "ankle_r", 0.055, 0.040, "trousers"),
    ("foot_l", "ankle_l", "toe_l", 0.045, 0.040, "shoes"),
    ("foot_r", "ankle_r", "toe_r", 0.045, 0.040, "shoes"),
)


@dataclass
class SyntheticCase:
    """What ``render_case`` wrote and its ground truth.

    folder, clip_path, markers_path, gt_path: str; camera: dict (see look_at_camera);
    frames: (F,) int64 1-based; xy: (F, 16, 2) float64 pixels; visible: (F, 16) bool;
    xyz_cam, xyz_world: (F, 16, 3) float64 metres; image_size: (W, H); fps: float;
    cameras: None for a still camera, else a list of every frame's camera (a pan; ``camera`` is
    frame 1's).
    """
    folder: str
    clip_path: str
    markers_path: str
    gt_path: str
    camera: dict
    frames: np.ndarray
    xy: np.ndarray
    visible: np.ndarray
    xyz_cam: np.ndarray
    xyz_world: np.ndarray
    image_size: tuple
    fps: float
    cameras: list = None

    def truth_tracks(self):
        """The ground-truth 2D joints as Tracks (confidence 1 where visible, 0.5 where hidden)."""
        return Tracks(image_size=tuple(self.image_size), fps=float(self.fps),
                      frames=self.frames.copy(), xy=self.xy.copy(),
                      confidence=np.where(self.visible, 1.0, 0.5))


# ---------------------------------------------------------------- textures

def _value_noise(rng, shape, cells):
    """(H, W) float32 smooth noise in [0, 1]: a random (cells x cells) grid resized bicubically."""
    grid = rng.random((max(2, cells[0]), max(2, cells[1]))).astype(np.float32)
    return np.clip(cv2.resize(grid, (shape[1], shape[0]), interpolation=cv2.INTER_CUBIC), 0, 1)


def _fabric_texture(rng, colour, *, size=(96, 48), pattern=None):
    """(H, W, 3) float32 BGR texture in [0, 255]: a base colour with weave, blotches and a pattern.

    Rows run along the bone, columns around it. pattern: "stripes", "checks", "plain" or None
    (random).
    """
    h, w = size
    base = np.asarray(colour, dtype=np.float32)
    blotch = _value_noise(rng, size, (6, 4)) - 0.5
    grain = rng.random(size).astype(np.float32) - 0.5
    tex = base * (1.0 + 0.35 * blotch[..., None] + 0.18 * grain[..., None])
    pattern = pattern or rng.choice(["stripes", "checks", "plain", "print"])
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    if pattern == "stripes":
        period = rng.uniform(8, 18)
        band = (np.sin(2 * np.pi * yy / period) > 0.3).astype(np.float32)
        tex *= (1.0 - 0.35 * band)[..., None]
    elif pattern == "checks":
        period = rng.uniform(10, 20)
        band = (np.sin(2 * np.pi * yy / period) > 0.5) ^ (np.sin(2 * np.pi * xx / period) > 0.5)
        tex *= (1.0 - 0.3 * band.astype(np.float32))[..., None]
    elif pattern == "print":
        for _ in range(int(rng.integers(4, 9))):
            centre = (int(rng.integers(0, w)), int(rng.integers(0, h)))
            accent = rng.uniform(40, 230, 3)
            cv2.circle(tex, centre, int(rng.integers(3, 8)), accent.tolist(), -1, cv2.LINE_AA)
    return np.clip(tex, 0, 255)


def _head_texture(rng, skin, hair, *, size=(96, 48)):
    """Skin with a hair cap on the top and back (rows near the top of the head), eyes-free."""
    tex = _fabric_texture(rng, skin, size=size, pattern="plain")
    h, w = size
    hair_tex = _fabric_texture(rng, hair, size=size, pattern="plain")
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    # hairline: the top ~40% of the head, lower at the sides
    hairline = 0.62 * h - 0.18 * h * np.abs(xx / (w - 1) - 0.5) * 2.0
    cap = (yy > hairline).astype(np.float32)[..., None]
    return tex * (1.0 - cap) + hair_tex * cap


def _materials(rng):
    """{material: texture} for one person, and per-part texture variations."""
    skin = SKIN_COLOURS[rng.integers(len(SKIN_COLOURS))]
    hair = HAIR_COLOURS[rng.integers(len(HAIR_COLOURS))]
    shirt = SHIRT_COLOURS[rng.integers(len(SHIRT_COLOURS))]
    trousers = TROUSER_COLOURS[rng.integers(len(TROUSER_COLOURS))]
    shoes = SHOE_COLOURS[rng.integers(len(SHOE_COLOURS))]
    shirt_pattern = rng.choice(["stripes", "checks", "plain", "print"])
    textures = {}
    for name, *_rest, material in PARTS:
        if material == "shirt":
            textures[name] = _fabric_texture(rng, shirt, pattern=shirt_pattern)
        elif material == "trousers":
            textures[name] = _fabric_texture(rng, trousers, pattern="plain")
        elif material == "skin":
            textures[name] = _fabric_texture(rng, skin, pattern="plain")
        elif material == "shoes":
            textures[name] = _fabric_texture(rng, shoes, pattern="plain")
        else:
            textures[name] = _head_texture(rng, skin, hair)
    return textures


# ---------------------------------------------------------------- the figure

def _part_segments(xyz, height_m):
    """{point name: (F, 3)} the joints plus the extra points the body parts are built on."""
    p = {name: xyz[:, i] for i, name in enumerate(JOINTS)}
    scale = height_m / 1.75
    left = p["hip_l"] - p["hip_r"]
    left /= np.linalg.norm(left, axis=1, keepdims=True)
    shoulder_axis = p["shoulder_l"] - p["shoulder_r"]
    shoulder_axis /= np.linalg.norm(shoulder_axis, axis=1, keepdims=True)
    up = np.array([0.0, 0.0, 1.0])
    # forward = left x up (the rest pose's convention: left = up x forward)
    forward = np.cross(left, up)
    forward /= np.linalg.norm(forward, axis=1, keepdims=True)
    spine = p["neck"] - p["pelvis"]
    out = dict(p)
    waist = p["pelvis"] + 0.10 * spine
    chest_top = p["pelvis"] + 0.80 * spine
    out["waist_l"] = waist + 0.05 * scale * left
    out["waist_r"] = waist - 0.05 * scale * left
    out["upper_chest_l"] = chest_top + 0.06 * scale * shoulder_axis
    out["upper_chest_r"] = chest_top - 0.06 * scale * shoulder_axis
    out["neck_base"] = p["pelvis"] + 0.85 * spine
    head = p["head_top"] - p["neck"]
    head_len = np.linalg.norm(head, axis=1, keepdims=True)
    head_dir = head / head_len
    out["head_low"] = p["neck"] + 0.095 * scale * head_dir + 0.015 * scale * forward
    out["head_high"] = p["head_top"] - 0.085 * scale * head_dir  # the skull top 7 mm above
    for side in ("l", "r"):
        arm = p[f"wrist_{side}"] - p[f"elbow_{side}"]
        arm_dir = arm / np.linalg.norm(arm, axis=1, keepdims=True)
        out[f"hand_tip_{side}"] = p[f"wrist_{side}"] + 0.075 * scale * arm_dir
        out[f"toe_{side}"] = p[f"ankle_{side}"] + 0.15 * scale * forward - 0.025 * scale * up
    return out


def _draw_capsule(image, zbuf, seg, texture, gain):
    """Composite one tapered capsule into ``image`` (H, W, 3) float32 with depth buffer ``zbuf``.

    seg: (a_xy, b_xy, a_r_px, b_r_px, a_z, b_z, a_R, b_R): image endpoints, their projected
    radii, camera depths and 3D radii (metres). The capsule's surface at a pixel is taken at
    depth z(t) - R(t) sqrt(1 - v^2), with t the position along the axis and v the signed
    distance from the axis over the local radius.
    """
    (a, b, ra, rb, za, zb, big_ra, big_rb) = seg
    h, w = zbuf.shape
    pad = max(ra, rb) + 1.0
    x0 = int(max(0, math.floor(min(a[0], b[0]) - pad)))
    x1 = int(min(w, math.ceil(max(a[0], b[0]) + pad) + 1))
    y0 = int(max(0, math.floor(min(a[1], b[1]) - pad)))
    y1 = int(min(h, math.ceil(max(a[1], b[1]) + pad) + 1))
    if x0 >= x1 or y0 >= y1:
        return
    ys, xs = np.mgrid[y0:y1, x0:x1].astype(np.float32)
    ab = np.asarray(b, np.float32) - np.asarray(a, np.float32)
    length2 = float(ab @ ab) + 1e-6
    # t = (p - a).(b - a) / |b - a|^2, the position of p's foot along the axis
    t_raw = ((xs - a[0]) * ab[0] + (ys - a[1]) * ab[1]) / length2
    t = np.clip(t_raw, 0.0, 1.0)
    dx = xs - (a[0] + t * ab[0])
    dy = ys - (a[1] + t * ab[1])
    radius = ra + t * (rb - ra)
    # v = signed distance from the axis / local radius (sign: which side of the axis)
    side = np.sign(ab[0] * dy - ab[1] * dx + 1e-9)
    distance = np.sqrt(dx * dx + dy * dy)
    v = side * distance / radius
    # coverage of the pixel by the outline, a one-pixel ramp across the edge (anti-aliasing)
    coverage = np.clip(radius - distance + 0.5, 0.0, 1.0)
    inside = coverage > 0.0
    bulge = np.sqrt(np.clip(1.0 - v * v, 0.0, 1.0))
    depth = za + t * (zb - za) - (big_ra + t * (big_rb - big_ra)) * bulge
    region = zbuf[y0:y1, x0:x1]
    mask = inside & (depth < region)
    if not mask.any():
        return
    th, tw = texture.shape[:2]
    # around: the arc angle asin(v) in [-pi/2, pi/2] -> columns; along: t extended over the caps
    map_x = ((np.arcsin(np.clip(v, -1, 1)) / np.pi + 0.5) * (tw - 1)).astype(np.float32)
    map_y = ((np.clip(t_raw, -0.25, 1.25) + 0.25) / 1.5 * (th - 1)).astype(np.float32)
    colour = cv2.remap(texture, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
    # Lambert-like shading: brighter where the surface faces the camera, a key light from the left
    shade = 0.45 + 0.45 * bulge - 0.12 * v
    patch = image[y0:y1, x0:x1]
    alpha = coverage[mask][:, None]
    patch[mask] = alpha * colour[mask] * (gain * shade[mask])[:, None] + (1.0 - alpha) * patch[mask]
    solid = mask & (coverage >= 0.5)
    region[solid] = depth[solid]


def _render_figure(image, zbuf, points_cam, camera, textures, height_m, gain):
    """Draw every body part of one frame; points_cam: {point: (3,)} camera metres."""
    scale = height_m / 1.75
    f = camera["focal_px"]
    for name, head, tail, r_head, r_tail, _material in PARTS:
        a3, b3 = points_cam[head], points_cam[tail]
        if a3[2] <= 0.05 or b3[2] <= 0.05:
            continue  # behind the camera: not drawn
        a2 = project_camera(a3, camera)
        b2 = project_camera(b3, camera)
        seg = (a2, b2, f * r_head * scale / a3[2], f * r_tail * scale / b3[2], a3[2], b3[2],
               r_head * scale, r_tail * scale)
        _draw_capsule(image, zbuf, seg, textures[name], gain)


def _joint_radii(height_m):
    """(16,) metres: the largest radius of the body parts meeting at each joint."""
    radii = np.zeros(len(JOINTS))
    for _name, head, tail, r_head, r_tail, _m in PARTS:
        for joint, r in ((head, r_head), (tail, r_tail)):
            if joint in JOINT_INDEX:
                radii[JOINT_INDEX[joint]] = max(radii[JOINT_INDEX[joint]], r)
    # joints inside parts built on extra points: the torso, the hips, the head
    radii[JOINT_INDEX["chest"]] = 0.115
    radii[JOINT_INDEX["pelvis"]] = 0.105
    radii[JOINT_INDEX["neck"]] = 0.095
    radii[JOINT_INDEX["head_top"]] = 0.095
    return radii * height_m / 1.75


def _visibility(zbuf, xy, xyz_cam, radii):
    """(16,) bool: a joint is visible when it is inside the image and no surface lies more than
    its own body part's radius (+2 cm) in front of it."""
    h, w = zbuf.shape
    out = np.zeros(len(JOINTS), dtype=bool)
    for j in range(len(JOINTS)):
        x, y = xy[j]
        if not (0 <= x <= w - 1 and 0 <= y <= h - 1):
            continue
        xi, yi = int(round(x)), int(round(y))
        window = zbuf[max(0, yi - 1):yi + 2, max(0, xi - 1):xi + 2]
        # visible: nearest surface at the joint no nearer than z_joint - (radius + 0.02 m)
        out[j] = window.max() >= xyz_cam[j, 2] - (1.3 * radii[j] + 0.02)
    return out


# ---------------------------------------------------------------- the room

def _room_textures(rng):
    """(floor, wall) float32 BGR tiling textures at 100 px per metre."""
    floor_colour = rng.uniform(70, 170, 3)
    floor = _fabric_texture(rng, floor_colour, size=(256, 256), pattern="plain")
    kind = rng.choice(["tiles", "planks"])
    yy, xx = np.mgrid[0:256, 0:256]
    if kind == "tiles":
        period = int(rng.choice([32, 64]))
        grout = ((yy % period) < 2) | ((xx % period) < 2)
        floor[grout] *= 0.6
    else:
        planks = (yy % 32) < 2
        floor[planks] *= 0.55
        for row in range(8):
            tint = rng.uniform(0.8, 1.15)
            floor[row * 32:(row + 1) * 32] *= tint
    wall_colour = rng.uniform(120, 220, 3)
    wall = _fabric_texture(rng, wall_colour, size=(256, 2048), pattern="plain")
    wall *= (0.85 + 0.3 * _value_noise(rng, (256, 2048), (3, 24)))[..., None]
    for _ in range(int(rng.integers(12, 24))):  # posters and frames on the 20 m of wall
        pw, ph = int(rng.integers(30, 110)), int(rng.integers(30, 90))
        x, y = int(rng.integers(0, 2048 - pw)), int(rng.integers(60, 256 - ph))
        poster = _fabric_texture(rng, rng.uniform(30, 240, 3), size=(ph, pw))
        for _ in range(int(rng.integers(2, 6))):
            p1 = (int(rng.integers(0, pw)), int(rng.integers(0, ph)))
            p2 = (int(rng.integers(0, pw)), int(rng.integers(0, ph)))
            cv2.rectangle(poster, p1, p2, rng.uniform(0, 255, 3).tolist(), -1)
        wall[y:y + ph, x:x + pw] = poster
        cv2.rectangle(wall, (x, y), (x + pw - 1, y + ph - 1), (30, 30, 30), 2)
    return np.clip(floor, 0, 255), np.clip(wall, 0, 255)


def _render_room(camera, rng, *, wall_distance, subject_distance, clutter_radius):
    """(H, W, 3) float32 BGR background: ray-cast floor (Z = 0) and a wall facing the camera,
    then boxes standing on the floor behind the subject."""
    w, h = camera["image_size"]
    floor_tex, wall_tex = _room_textures(rng)
    rotation, t = camera["R_world_to_cam"], camera["t_world_to_cam"]
    eye = -rotation.T @ t
    cx, cy = camera["principal_point"]
    f = camera["focal_px"]
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float64)
    # ray direction in world: d = R^T K^-1 (u, v, 1)
    rays_cam = np.stack([(xs - cx) / f, (ys - cy) / f, np.ones_like(xs)], axis=-1)
    rays = rays_cam @ rotation
    # floor: eye + s d with Z = 0  ->  s = -eye_z / d_z (only for rays going down)
    s_floor = np.where(rays[..., 2] < -1e-9, -eye[2] / np.minimum(rays[..., 2], -1e-9), np.inf)
    horizontal = rotation[2].copy()
    horizontal[2] = 0.0
    horizontal /= np.linalg.norm(horizontal)
    # wall: the vertical plane {x : (x - eye).n = wall_distance}, n the horizontal view direction
    denom = rays @ horizontal
    s_wall = np.where(denom > 1e-9, wall_distance / np.maximum(denom, 1e-9), np.inf)
    use_floor = s_floor < s_wall
    s = np.where(use_floor, s_floor, s_wall)
    s = np.where(np.isfinite(s), s, 1e3)
    hits = eye + rays * s[..., None]
    side_axis = np.cross(horizontal, [0.0, 0.0, 1.0])
    px_per_m = 100.0
    floor_u = (hits[..., 0] * px_per_m).astype(np.float32)
    floor_v = (hits[..., 1] * px_per_m).astype(np.float32)
    # the wall's texture is centred on the camera, so the 20 m of it never wrap in view
    wall_u = (((hits - eye) @ side_axis) * px_per_m + wall_tex.shape[1] / 2).astype(np.float32)
    wall_v = ((wall_tex.shape[0] - 1) - hits[..., 2] * px_per_m).astype(np.float32)
    floor_img = cv2.remap(floor_tex, np.mod(floor_u, floor_tex.shape[1]),
                          np.mod(floor_v, floor_tex.shape[0]), cv2.INTER_LINEAR,
                          borderMode=cv2.BORDER_WRAP)
    wall_img = cv2.remap(wall_tex, wall_u, wall_v, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
    room = np.where(use_floor[..., None], floor_img, wall_img).astype(np.float32)
    # the far floor fades a little (distance haze), and a skirting line marks the wall's foot
    haze = np.clip((s - 3.0) / 25.0, 0.0, 0.4)[..., None].astype(np.float32)
    room = room * (1.0 - haze) + 160.0 * haze
    skirting = ~use_floor & (hits[..., 2] < 0.1)
    room[skirting] *= 0.6
    _draw_boxes(room, camera, rng, subject_distance=subject_distance, radius=clutter_radius,
                wall_distance=wall_distance, eye=eye, horizontal=horizontal)
    return cv2.GaussianBlur(room, (0, 0), 0.7)


def _draw_boxes(room, camera, rng, *, subject_distance, radius, wall_distance, eye, horizontal):
    """Boxes on the floor between the subject's region and the wall, far ones drawn first.

    Distances are along the camera's horizontal view direction from the eye, metres; the boxes
    stand beyond ``subject_distance + radius`` so they never hide the subject.
    """
    boxes = []
    near = subject_distance + radius + 0.7
    for _ in range(int(rng.integers(3, 7))):
        lateral = rng.uniform(-1.0, 1.0) * (radius + 2.5)
        dist = rng.uniform(near, max(near + 0.2, wall_distance - 0.6))
        side_axis = np.cross(horizontal, [0.0, 0.0, 1.0])
        base = eye + horizontal * dist + side_axis * lateral
        base[2] = 0.0
        size = rng.uniform([0.3, 0.3, 0.3], [1.1, 1.0, 1.4])
        yaw = rng.uniform(0, math.pi / 2)
        boxes.append((dist, base, size, yaw, rng.uniform(50, 230, 3)))
    boxes.sort(key=lambda b: -b[0])
    for dist, base, size, yaw, colour in boxes:
        c, s = math.cos(yaw), math.sin(yaw)
        ex = np.array([c, s, 0.0]) * size[0] / 2
        ey = np.array([-s, c, 0.0]) * size[1] / 2
        ez = np.array([0.0, 0.0, size[2]])
        corners = np.array([base + sx * ex + sy * ey + sz * ez
                            for sz in (0, 1) for sy in (-1, 1) for sx in (-1, 1)])
        cam = world_to_camera(corners, camera)
        if (cam[:, 2] < 0.2).any():
            continue
        pix = project_camera(cam, camera)
        faces = ((0, 1, 3, 2), (4, 5, 7, 6), (0, 1, 5, 4), (2, 3, 7, 6), (0, 2, 6, 4),
                 (1, 3, 7, 5))
        shades = (0.55, 1.0, 0.8, 0.7, 0.75, 0.65)
        order = sorted(range(6), key=lambda k: -cam[list(faces[k]), 2].mean())
        for k in order:
            poly = np.round(pix[list(faces[k])] * 4).astype(np.int32)
            cv2.fillConvexPoly(room, poly, (colour * shades[k]).tolist(), cv2.LINE_AA, shift=2)
        top = np.round(pix[[4, 5, 7, 6]] * 4).astype(np.int32)
        cv2.polylines(room, [top], True, (colour * 0.4).tolist(), 1, cv2.LINE_AA, shift=2)


# ---------------------------------------------------------------- the case

def _place_camera(xyz_world, motion, image_size, rng, focal_px, margin_px, *, pan=False):
    """A level-ish camera that keeps every joint at least ``margin_px`` inside the image.

    Returns (camera of frame 1, per-frame cameras or None). With ``pan`` the camera turns to
    follow the pelvis (panning_cameras), so it can stand nearer a subject that travels.
    """
    w, h = image_size
    pelvis = xyz_world[:, JOINT_INDEX["pelvis"]]
    centre = np.array([pelvis[:, 0].mean(), pelvis[:, 1].mean(), 0.0])
    left = xyz_world[0, JOINT_INDEX["hip_l"]] - xyz_world[0, JOINT_INDEX["hip_r"]]
    # the subject faces left x up = (left_y, -left_x, 0) on the first frame
    facing_dir = np.array([left[1], -left[0]]) / np.hypot(left[0], left[1])
    if motion in ("walk", "run"):
        azimuth = rng.uniform(35, 70) * rng.choice([-1, 1])
    else:
        azimuth = rng.uniform(-30, 30)
    a = math.radians(azimuth)
    # the camera stands in front of the subject, turned by the azimuth about the vertical
    to_camera = np.array([facing_dir[0] * math.cos(a) - facing_dir[1] * math.sin(a),
                          facing_dir[0] * math.sin(a) + facing_dir[1] * math.cos(a), 0.0])
    eye_height = rng.uniform(1.1, 1.7)
    target = centre + np.array([0.0, 0.0, rng.uniform(0.8, 1.0)])
    extent = np.ptp(pelvis[:, :2], axis=0).max() if len(pelvis) > 1 else 0.0
    distance = 3.2 + (0.0 if pan else 0.6 * extent)
    for _ in range(40):
        eye = centre + to_camera * distance
        eye[2] = eye_height
        camera = look_at_camera(eye, target, focal_px=focal_px, image_size=image_size)
        cameras = panning_cameras(camera, pelvis[:, :2]) if pan else None
        xy = _project_per_frame(xyz_world, camera, cameras)
        if (xy[..., 0].min() >= margin_px and xy[..., 0].max() <= w - 1 - margin_px
                and xy[..., 1].min() >= margin_px and xy[..., 1].max() <= h - 1 - margin_px):
            return (camera if cameras is None else cameras[0]), cameras
        distance *= 1.08
    raise VidmocapError("synthetic camera: cannot keep the subject inside the image")


def _camera_space(xyz_world, camera, cameras):
    """(F, 16, 3) camera metres: through ``camera``, or frame k through ``cameras[k]``."""
    if cameras is None:
        return world_to_camera(xyz_world, camera)
    return np.stack([world_to_camera(xyz_world[k], c) for k, c in enumerate(cameras)])


def _project_per_frame(xyz_world, camera, cameras):
    """(F, 16, 2) pixels through ``camera``, or frame k through ``cameras[k]``."""
    return project_camera(_camera_space(xyz_world, camera, cameras), camera)


def _gt_json(case, fps, image_size, clip_name, motion):
    joints = {}
    for i, name in enumerate(JOINTS):
        joints[name] = {"xy": np.round(case.xy[:, i], 3).tolist(),
                        "visible": [bool(v) for v in case.visible[:, i]],
                        "xyz_cam": np.round(case.xyz_cam[:, i], 5).tolist(),
                        "xyz_world": np.round(case.xyz_world[:, i], 5).tolist()}
    camera = camera_to_json(case.camera)
    camera["moving"] = case.cameras is not None
    if case.cameras is not None:
        per_frame = [camera_to_json(c) for c in case.cameras]
        camera["R_world_to_cam_per_frame"] = [c["R_world_to_cam"] for c in per_frame]
        camera["t_world_to_cam_per_frame"] = [c["t_world_to_cam"] for c in per_frame]
    return {"clip": clip_name, "source": f"vidmocap synthetic {motion}",
            "image_size": list(image_size), "fps": float(fps),
            "frames": [int(f) for f in case.frames], "camera": camera, "joints": joints}


def _occluder_segment(xyz_world, eye):
    """A pillar (0.1 m radius, 2.3 m tall) 1 m in front of the subject's mid-clip position, on
    its line to the camera (0.2 m to the side for a subject that does not travel): the world
    end-points (a, b) in metres and the radius."""
    pelvis = xyz_world[:, JOINT_INDEX["pelvis"]]
    mid = pelvis[len(pelvis) // 2] * [1.0, 1.0, 0.0]
    towards = (eye - mid) * [1.0, 1.0, 0.0]
    towards /= np.linalg.norm(towards)
    base = mid + 1.0 * towards
    if np.ptp(pelvis[:, :2], axis=0).max() < 0.3:
        base += 0.2 * np.cross([0.0, 0.0, 1.0], towards)
    return base, base + [0.0, 0.0, 2.3], 0.1


def _intrinsics(camera):
    """K (3, 3): [[f, 0, cx], [0, f, cy], [0, 0, 1]]."""
    f = camera["focal_px"]
    cx, cy = camera["principal_point"]
    return np.array([[f, 0.0, cx], [0.0, f, cy], [0.0, 0.0, 1.0]])


def _panorama_camera(cameras, *, max_width_factor=4.0):
    """One wide camera at the pan's eye that sees everything any of ``cameras`` sees.

    It faces the mean view direction with the same pitch and focal length; its image is the
    bounding box of every camera's image corners seen through it, with the principal point moved
    to match. A pan too wide for one flat image (over ~110 deg) is an error.
    """
    forward = np.mean([c["R_world_to_cam"][2] for c in cameras], axis=0)
    first = cameras[0]
    eye = -first["R_world_to_cam"].T @ first["t_world_to_cam"]
    w, h = first["image_size"]
    wide = look_at_camera(eye, eye + forward, focal_px=first["focal_px"], image_size=(w, h),
                          world_up=first["world_up"])
    corners = np.array([[0.0, 0.0, 1.0], [w - 1.0, 0.0, 1.0], [0.0, h - 1.0, 1.0],
                        [w - 1.0, h - 1.0, 1.0]])
    seen = []
    for camera in cameras:
        # a corner's ray in world: d = R^T K^-1 (u, v, 1); in the wide camera: R_wide d
        rays = corners @ np.linalg.inv(_intrinsics(camera)).T @ camera["R_world_to_cam"]
        rays_wide = rays @ wide["R_world_to_cam"].T
        if (rays_wide[:, 2] < 0.2 * np.linalg.norm(rays_wide, axis=1)).any():
            raise VidmocapError("synthetic camera: the pan is too wide for one background image")
        seen.append(wide["focal_px"] * rays_wide[:, :2] / rays_wide[:, 2:])
    seen = np.concatenate(seen)
    lo, hi = np.floor(seen.min(axis=0)) - 2.0, np.ceil(seen.max(axis=0)) + 2.0
    size = (int(hi[0] - lo[0]) + 1, int(hi[1] - lo[1]) + 1)
    if size[0] > max_width_factor * w or size[1] > max_width_factor * h:
        raise VidmocapError("synthetic camera: the pan is too wide for one background image")
    wide["image_size"] = size
    wide["principal_point"] = -lo
    return wide


def _pan_homography(wide, camera):
    """H (3, 3) from the wide camera's pixels to ``camera``'s: K R R_wide^T K_wide^-1 (a pure
    rotation about the common eye)."""
    return (_intrinsics(camera) @ camera["R_world_to_cam"] @ wide["R_world_to_cam"].T
            @ np.linalg.inv(_intrinsics(wide)))


def render_frames(xyz_world, camera, *, seed=0, height_m=1.75, noise_sigma=3.0, lighting=0.08,
                  fps=30.0, wall_distance=None, occluder=False, cameras=None, others=()):
    """Yield (frame number, (H, W, 3) uint8 BGR image, (16,) bool visible) for each frame.

    xyz_world: (F, 16, 3) metres; camera: dict of look_at_camera. ``noise_sigma``: sensor noise,
    grey levels; ``lighting``: relative amplitude of a slow change of brightness; ``occluder``:
    a pillar stands between the camera and the subject's mid-clip position, so a walker passes
    behind it (the visibility flags record what it hides); cameras: None for a still camera, or
    one camera per frame turning about ``camera``'s eye (panning_cameras): the room is then
    rendered once through a wider camera and turned into every frame's view by a homography.
    others: more people, each (F, 16, 3) world metres, in their own clothes (drawn into the same
    depth buffer, so they may hide the subject; the visibility flags are the subject's).
    """
    others_textures = [_materials(np.random.default_rng([seed, 2 + i])) for i in range(len(others))]
    rng = np.random.default_rng(seed)
    w, h = camera["image_size"]
    textures = _materials(rng)
    per_frame = cameras if cameras is not None else [camera] * xyz_world.shape[0]
    xyz_cam = _camera_space(xyz_world, camera, cameras)
    pelvis = xyz_world[:, JOINT_INDEX["pelvis"]]
    spread = float(np.ptp(pelvis[:, :2], axis=0).max()) if len(pelvis) > 1 else 0.0
    backdrop = camera if cameras is None else _panorama_camera(cameras)
    eye = -backdrop["R_world_to_cam"].T @ backdrop["t_world_to_cam"]
    horizontal = backdrop["R_world_to_cam"][2] * [1.0, 1.0, 0.0]
    horizontal /= np.linalg.norm(horizontal)
    subject_distance = float(((pelvis - eye) @ horizontal).mean())
    wall_distance = wall_distance or subject_distance + 0.5 * spread + rng.uniform(2.0, 4.0)
    room = _render_room(backdrop, rng, wall_distance=wall_distance,
                        subject_distance=subject_distance, clutter_radius=0.5 * spread)
    noise = rng.normal(0.0, 1.0, (h + 32, w + 32, 3)).astype(np.float32)
    radii = _joint_radii(height_m)
    light_phase = rng.uniform(0, 2 * math.pi)
    light_period_s = rng.uniform(2.0, 4.0)
    pillar = None
    if occluder:
        pillar_rng = np.random.default_rng([seed, 1])  # leaves the other random choices alone
        pillar = (_occluder_segment(xyz_world, eye),
                  _fabric_texture(pillar_rng, pillar_rng.uniform(60, 200, 3), pattern="stripes"))
    for k in range(xyz_world.shape[0]):
        view = per_frame[k]
        # brightness gain g(t) = 1 + lighting sin(2 pi t / T + phase)
        gain = 1.0 + lighting * math.sin(2 * math.pi * k / (fps * light_period_s) + light_phase)
        if cameras is None:
            image = room * gain
        else:
            image = cv2.warpPerspective(room, _pan_homography(backdrop, view), (w, h),
                                        flags=cv2.INTER_LINEAR,
                                        borderMode=cv2.BORDER_REPLICATE) * gain
        _draw_shadow(image, xyz_world[k], view, height_m)
        zbuf = np.full((h, w), np.inf, dtype=np.float32)
        if pillar is not None:
            (a_world, b_world, radius), texture = pillar
            a3, b3 = world_to_camera(np.array([a_world, b_world]), view)
            f = view["focal_px"]
            seg = (project_camera(a3, view), project_camera(b3, view), f * radius / a3[2],
                   f * radius / b3[2], a3[2], b3[2], radius, radius)
            _draw_capsule(image, zbuf, seg, texture, gain)
        points = _part_segments(xyz_world[k:k + 1], height_m)
        points_cam = {name: world_to_camera(p[0], view) for name, p in points.items()}
        _render_figure(image, zbuf, points_cam, view, textures, height_m, gain)
        for other, other_textures in zip(others, others_textures):
            points = _part_segments(other[k:k + 1], height_m)
            _render_figure(image, zbuf, {name: world_to_camera(p[0], view)
                                         for name, p in points.items()},
                           view, other_textures, height_m, gain)
        xy = project_camera(xyz_cam[k], view)
        visible = _visibility(zbuf, xy, xyz_cam[k], radii)
        dy, dx = rng.integers(0, 32, 2)
        image += noise_sigma * noise[dy:dy + h, dx:dx + w]
        yield k + 1, np.clip(image + 0.5, 0, 255).astype(np.uint8), visible


def _draw_shadow(image, xyz_world, camera, height_m):
    """A soft darkening of the floor under the body (an ambient-occlusion blob)."""
    pelvis = xyz_world[JOINT_INDEX["pelvis"]]
    ankles = xyz_world[[JOINT_INDEX["ankle_l"], JOINT_INDEX["ankle_r"]]]
    centre = np.array([pelvis[0], pelvis[1], 0.0])
    half = max(0.25 * height_m / 1.75, 0.5 * np.linalg.norm(ankles[0, :2] - ankles[1, :2]) + 0.15)
    angles = np.linspace(0, 2 * math.pi, 24, endpoint=False)
    ring = centre + np.stack([half * np.cos(angles), half * np.sin(angles), np.zeros(24)], axis=1)
    cam = world_to_camera(ring, camera)
    if (cam[:, 2] < 0.2).any():
        return
    pix = project_camera(cam, camera)
    sigma = max(1.0, 0.1 * float(np.ptp(pix[:, 0])))
    pad = int(3 * sigma) + 2
    x0, y0 = np.floor(pix.min(axis=0)).astype(int) - pad
    x1, y1 = np.ceil(pix.max(axis=0)).astype(int) + pad
    h, w = image.shape[:2]
    x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, w), min(y1, h)
    if x0 >= x1 or y0 >= y1:
        return
    mask = np.zeros((y1 - y0, x1 - x0), np.float32)
    cv2.fillPoly(mask, [np.round((pix - [x0, y0]) * 4).astype(np.int32)], 1.0, cv2.LINE_AA, shift=2)
    mask = cv2.GaussianBlur(mask, (0, 0), sigma)
    image[y0:y1, x0:x1] *= (1.0 - 0.35 * mask)[..., None]


COMPANION_DEPTH = 0.6     # the companion's distance from the camera over the subject's
COMPANION_SIDE_M = 0.9    # and how far it stands beside the subject's line of sight, metres


def _companion(xyz_world, motion, camera, n_frames, fps, height_m, seed, motion_options):
    """A second person's world joints (F, 16, 3): the same motion from another seed (or the
    given array), moved towards the camera to COMPANION_DEPTH of the subject's distance and
    COMPANION_SIDE_M along the camera's x axis."""
    if isinstance(motion, str):
        other = MOTIONS[motion](n_frames, fps=fps, height_m=height_m, seed=seed + 7,
                                **(motion_options or {}))
    else:
        other = xyz_world.copy()
    eye = -camera["R_world_to_cam"].T @ camera["t_world_to_cam"]
    side = camera["R_world_to_cam"][0] * [1.0, 1.0, 0.0]
    side /= np.linalg.norm(side)
    pelvis = xyz_world[:, JOINT_INDEX["pelvis"]].mean(axis=0)
    # move the whole track: its mean pelvis to eye + depth (pelvis - eye) + side, on the floor
    target = eye + COMPANION_DEPTH * (pelvis - eye) + COMPANION_SIDE_M * side
    shift = target - other[:, JOINT_INDEX["pelvis"]].mean(axis=0)
    shift[2] = 0.0
    return other + shift


def render_case(out_dir, *, motion="walk", n_frames=90, image_size=(640, 360), seed=0, fps=30.0,
                height_m=1.75, focal_px=None, camera=None, noise_sigma=3.0, lighting=0.08,
                image_sequence=False, marker_noise_px=0.0, occluder=False, motion_options=None,
                pan=False, companion=False, progress=None):
    """Render a synthetic case folder in the benchmark's format; returns SyntheticCase.

    out_dir: folder to create (files inside are replaced); motion: "walk", "run" or "wave"
    (core.sample MOTIONS) or an (F, 16, 3) world-joint array in metres; image_size: (W, H)
    pixels;
    focal_px: default 35 mm on a 36 mm sensor (0.972 W); camera: a look_at_camera dict, whose
    image_size then wins (default: placed from ``seed`` so the subject stays inside the image,
    seen from 35-70 deg off its front for a walk or a run, within 30 deg of it otherwise);
    image_sequence: write frames/00001.png ... instead of clip.mp4; marker_noise_px: Gaussian
    error of the frame-one markers (an artist's hand); occluder: a pillar the subject passes
    behind (see render_frames); motion_options: extra keywords for the motion function;
    pan: the camera stays where it is but turns (yaw only) to follow the pelvis in every frame;
    the case's camera is then frame 1's, ``cameras`` holds every frame's, and gt.json's camera
    has "moving": true with R_world_to_cam_per_frame / t_world_to_cam_per_frame;
    companion: a second person of the same motion (its own seed and clothes) walks between
    the camera and the subject at COMPANION_DEPTH of its distance, beside it in the image: nearer
    and larger, so a tracker must follow the marked one, not the most prominent;
    progress: callable(done, total).
    All random choices (gait variation, camera, clothes, room, noise) follow ``seed``.
    """
    rng = np.random.default_rng(seed)
    if isinstance(motion, str):
        if motion not in MOTIONS:
            raise VidmocapError(f"synthetic motion {motion!r}: expected one of "
                                f"{', '.join(MOTIONS)}")
        xyz_world = MOTIONS[motion](n_frames, fps=fps, height_m=height_m, seed=seed,
                                    **(motion_options or {}))
        motion_name = motion
    else:
        xyz_world = np.asarray(motion, dtype=np.float64)
        motion_name = "custom"
        n_frames = xyz_world.shape[0]
    w, h = (int(v) for v in (camera["image_size"] if camera is not None else image_size))
    if camera is None:
        focal = focal_px or 35.0 / 36.0 * w
        camera, cameras = _place_camera(xyz_world, motion_name, (w, h), rng, focal,
                                        margin_px=0.06 * h, pan=pan)
    else:
        cameras = panning_cameras(camera, xyz_world[:, JOINT_INDEX["pelvis"], :2]) if pan else None
        camera = camera if cameras is None else cameras[0]
    others = [_companion(xyz_world, motion, camera, n_frames, fps, height_m, seed,
                         motion_options)] if companion else []
    xyz_cam = _camera_space(xyz_world, camera, cameras)
    if (xyz_cam[..., 2] <= 0.1).any():
        raise VidmocapError("synthetic camera: joints behind the camera")
    xy = project_camera(xyz_cam, camera)
    os.makedirs(out_dir, exist_ok=True)
    clip_name = "frames" if image_sequence else "clip.mp4"
    clip_path = os.path.join(out_dir, clip_name)
    visible = np.zeros((n_frames, len(JOINTS)), dtype=bool)
    work = tempfile.mkdtemp(prefix=".render-", dir=out_dir)
    try:
        if image_sequence:
            os.makedirs(os.path.join(work, "frames"))
            writer = None
        else:
            writer = cv2.VideoWriter(os.path.join(work, "clip.mp4"),
                                     cv2.VideoWriter_fourcc(*"mp4v"), float(fps), (w, h))
            if not writer.isOpened():
                raise VidmocapError(f"{clip_path}: OpenCV cannot write an mp4v movie here")
        for number, image, vis in render_frames(xyz_world, camera, seed=seed + 1, height_m=height_m,
                                                noise_sigma=noise_sigma, lighting=lighting,
                                                fps=fps, occluder=occluder, cameras=cameras,
                                                others=others):
            visible[number - 1] = vis
            if writer is None:
                cv2.imwrite(os.path.join(work, "frames", f"{number:05d}.png"), image)
            else:
                writer.write(image)
            if progress:
                progress(number, n_frames)
        if writer is not None:
            writer.release()
        if os.path.isdir(clip_path):
            shutil.rmtree(clip_path)
        os.replace(os.path.join(work, clip_name), clip_path)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    case = SyntheticCase(folder=str(out_dir), clip_path=clip_path,
                         markers_path=os.path.join(out_dir, "markers.json"),
                         gt_path=os.path.join(out_dir, "gt.json"), camera=camera,
                         frames=np.arange(1, n_frames + 1, dtype=np.int64), xy=xy,
                         visible=visible, xyz_cam=xyz_cam, xyz_world=xyz_world,
                         image_size=(w, h), fps=float(fps), cameras=cameras)
    marked = xy[0] + rng.normal(0.0, marker_noise_px, xy[0].shape) if marker_noise_px else xy[0]
    marked = np.clip(marked, 0.0, [w - 1.0, h - 1.0])
    write_markers(case.markers_path, Markers(image_size=(w, h), frame=1, xy=marked))
    with open(case.gt_path + ".tmp", "w", encoding="utf-8") as f:
        json.dump(_gt_json(case, fps, (w, h), clip_name, motion_name), f, separators=(",", ":"))
    os.replace(case.gt_path + ".tmp", case.gt_path)
    return case
