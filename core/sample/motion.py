"""Procedural 3D human motion with known joints, for test clips and the built-in sample.

The body is the 16-joint skeleton of core.body (bone lengths from ``bone_lengths(height)``),
posed by forward kinematics: every bone's vector is its rest vector turned by the product of the
joint rotations from the pelvis down, so bone lengths are exactly constant in every frame.

Frames: world metres, Z up, the floor is Z = 0. The body's own frame is that of
``REST_POSE_UNIT``: X to the person's left, Z up, the person faces -Y. Rotations about the body's
X (left) axis by a positive angle tip "up" towards "forward"; hence thigh and upper-arm flexion
(swinging forwards) are negative X rotations, knee flexion positive (the shin folds back, the knee
points forwards) and elbow flexion negative (the forearm folds forwards).
"""

import math

import numpy as np

from ..body import BONES, JOINT_INDEX, JOINTS, REST_POSE_UNIT

ANKLE_HEIGHT_UNIT = REST_POSE_UNIT["ankle_l"][2]
GRAVITY_MPS2 = 9.81


def rot_x(angle):
    """(..., 3, 3) rotations about X by ``angle`` radians (array-like, any shape)."""
    a = np.asarray(angle, dtype=np.float64)
    c, s = np.cos(a), np.sin(a)
    out = np.zeros(a.shape + (3, 3))
    out[..., 0, 0] = 1.0
    out[..., 1, 1], out[..., 1, 2] = c, -s
    out[..., 2, 1], out[..., 2, 2] = s, c
    return out


def rot_y(angle):
    """(..., 3, 3) rotations about Y by ``angle`` radians."""
    a = np.asarray(angle, dtype=np.float64)
    c, s = np.cos(a), np.sin(a)
    out = np.zeros(a.shape + (3, 3))
    out[..., 1, 1] = 1.0
    out[..., 0, 0], out[..., 0, 2] = c, s
    out[..., 2, 0], out[..., 2, 2] = -s, c
    return out


def rot_z(angle):
    """(..., 3, 3) rotations about Z by ``angle`` radians."""
    a = np.asarray(angle, dtype=np.float64)
    c, s = np.cos(a), np.sin(a)
    out = np.zeros(a.shape + (3, 3))
    out[..., 2, 2] = 1.0
    out[..., 0, 0], out[..., 0, 1] = c, -s
    out[..., 1, 0], out[..., 1, 1] = s, c
    return out


def _bump(phase, centre, sharpness):
    """A smooth periodic bump in [0, 1]: exp(k (cos(phase - centre) - 1)) (von Mises shape)."""
    return np.exp(sharpness * (np.cos(phase - centre) - 1.0))


def forward_kinematics(local_rotations, root_world, heading, *, height_m):
    """Pose the skeleton: world joints (F, 16, 3) float64, metres.

    local_rotations: {bone name: (F, 3, 3)} rotation of the bone relative to its parent bone
    (identity when missing; the spine and the hip bones are children of the pelvis frame, given
    as the key "pelvis"); root_world: (F, 3) pelvis position, metres; heading: (F,) radians,
    rotation of the whole body about world Z.
    """
    n = root_world.shape[0]
    eye = np.broadcast_to(np.eye(3), (n, 3, 3))
    rest = {name: height_m * np.asarray(p, dtype=np.float64) for name, p in REST_POSE_UNIT.items()}
    global_rot = {"pelvis": rot_z(heading) @ local_rotations.get("pelvis", eye)}
    xyz = np.empty((n, len(JOINTS), 3))
    xyz[:, JOINT_INDEX["pelvis"]] = root_world
    parent_bone = {tail: name for name, _head, tail in BONES}
    for name, head, tail in BONES:  # parents come before children in BONES
        parent = global_rot["pelvis"] if head == "pelvis" else global_rot[parent_bone[head]]
        global_rot[name] = parent @ local_rotations.get(name, eye)
        # joint_tail = joint_head + R_global(bone) (rest_tail - rest_head): lengths stay constant
        xyz[:, JOINT_INDEX[tail]] = (xyz[:, JOINT_INDEX[head]]
                                     + global_rot[name] @ (rest[tail] - rest[head]))
    return xyz


def _stand_on_floor(xyz, height_m):
    """Lift or lower each frame so that its lowest ankle is at ankle height above Z = 0."""
    ankles = xyz[:, [JOINT_INDEX["ankle_l"], JOINT_INDEX["ankle_r"]], 2]
    # dz = h_ankle - min(z_ankle_l, z_ankle_r): the stance foot touches the floor
    dz = ANKLE_HEIGHT_UNIT * height_m - ankles.min(axis=1)
    out = xyz.copy()
    out[:, :, 2] += dz[:, None]
    return out


def _jitter(rng, scale):
    """1 + a uniform relative change in [-scale, scale] (1 when there is no generator)."""
    return 1.0 if rng is None else 1.0 + rng.uniform(-scale, scale)


def _travel(rot, t, *, fps, height_m, speed_mps, turn_deg_per_s, start_xy, heading_deg):
    """Pose the joint rotations ``rot`` on a root travelling along its facing direction
    R_z(heading) (0, -1, 0) at ``speed_mps``, turning at ``turn_deg_per_s``; t: (F,) seconds.
    Returns (F, 16, 3) float64 world metres (before the feet are put on the floor)."""
    heading = math.radians(heading_deg) + math.radians(turn_deg_per_s) * t
    dt = 1.0 / float(fps)
    forward = np.stack([np.sin(heading), -np.cos(heading)], axis=1)
    travelled = np.cumsum(forward * speed_mps * dt, axis=0) - forward[:1] * speed_mps * dt
    root = np.zeros((len(t), 3))
    root[:, :2] = np.asarray(start_xy, dtype=np.float64) + travelled
    root[:, 2] = REST_POSE_UNIT["pelvis"][2] * height_m
    return forward_kinematics(rot, root, heading, height_m=height_m)


def walk_motion(n_frames, *, fps=30.0, height_m=1.75, speed_mps=1.2, turn_deg_per_s=0.0,
                start_xy=(0.0, 0.0), heading_deg=0.0, seed=None):
    """A periodic walking gait: (n_frames, 16, 3) float64 world joints, metres (Z up, floor Z=0).

    Hip flexion is sinusoidal; the knee flexes in loading response (~15 deg) and in swing
    (~60 deg); arms swing opposite to the legs with the elbows slightly flexed; the pelvis twists
    and lists with the stride and the thorax counter-rotates; the stance ankle stays on the floor,
    which gives the pelvis its bob. The walker starts at ``start_xy`` facing ``heading_deg``
    (0: facing world -Y, as the rest pose), walks at ``speed_mps`` along its heading and turns
    at ``turn_deg_per_s``; the pelvis glides at that constant speed, so the stance foot slides
    a little (~10 cm per step, as in raw tracking). ``seed`` (int) varies cadence, amplitudes and
    phase a little; None gives the nominal gait.
    """
    rng = None if seed is None else np.random.default_rng(seed)
    t = np.arange(n_frames) / float(fps)
    # cadence ~ 1.8 steps/s at 1.2 m/s for a 1.75 m person; scales with speed and height
    stride_hz = 0.9 * _jitter(rng, 0.08) * math.sqrt(max(speed_mps, 0.05) / 1.2) \
        * math.sqrt(1.75 / height_m)
    phase0 = 0.0 if rng is None else rng.uniform(0.0, 2.0 * math.pi)
    phase_l = 2.0 * math.pi * stride_hz * t + phase0
    phase_r = phase_l + math.pi
    # hip flexion amplitude so that a stride covers speed / stride_hz metres with leg length L:
    # 2 L sin(amplitude) ~ step length = speed / (2 stride_hz)
    leg = 0.491 * height_m
    step = speed_mps / (2.0 * stride_hz)
    hip_amp = math.asin(min(0.45, 0.5 * step / leg)) * _jitter(rng, 0.1)
    hip_mean = math.radians(6.0)
    rot = {}
    for side, phase in (("l", phase_l), ("r", phase_r)):
        out = 1.0 if side == "l" else -1.0  # abduction sign: the left limb goes to +X
        hip_flex = hip_mean + hip_amp * np.sin(phase)
        # knee: swing peak just before the thigh passes vertical, loading peak after heel strike
        swing_knee = math.radians(56.0) * _jitter(rng, 0.1)
        knee = (math.radians(4.0) + swing_knee * _bump(phase, -0.35, 2.2)
                + math.radians(13.0) * _bump(phase, 2.2, 4.0))
        rot[f"thigh_{side}"] = rot_y(-out * math.radians(3.0)) @ rot_x(-hip_flex)
        rot[f"shin_{side}"] = rot_x(knee)
        # arms swing against the same side's leg
        arm_amp = math.radians(16.0) * _jitter(rng, 0.2) * min(1.5, speed_mps / 1.2)
        shoulder_flex = math.radians(2.0) - arm_amp * np.sin(phase)
        elbow_flex = math.radians(18.0) + math.radians(12.0) * _bump(phase, math.pi, 1.5)
        rot[f"upper_arm_{side}"] = rot_y(-out * math.radians(9.0)) @ rot_x(-shoulder_flex)
        rot[f"forearm_{side}"] = rot_x(-elbow_flex)
    twist = math.radians(5.0) * np.sin(phase_l)  # the pelvis turns with the leading leg
    list_ = math.radians(3.0) * np.sin(2.0 * phase_l + 0.6)
    rot["pelvis"] = rot_z(-twist) @ rot_y(list_)
    lean = math.radians(4.0) * _jitter(rng, 0.5)
    rot["spine"] = rot_x(lean) @ rot_z(1.6 * twist) @ rot_y(-0.8 * list_)
    rot["neck"] = rot_x(-0.5 * lean)
    rot["head"] = rot_z(-0.6 * twist)
    xyz = _travel(rot, t, fps=fps, height_m=height_m, speed_mps=speed_mps,
                  turn_deg_per_s=turn_deg_per_s, start_xy=start_xy, heading_deg=heading_deg)
    return _stand_on_floor(xyz, height_m)


def wave_motion(n_frames, *, fps=30.0, height_m=1.75, arm="right", start_xy=(0.0, 0.0),
                heading_deg=0.0, seed=None):
    """Standing and waving one hand above the shoulder: (n_frames, 16, 3) float64, metres.

    The waving upper arm is raised sideways (~120 deg) and a little forwards; the elbow flexes
    and extends at ~1.5 Hz so the hand sweeps towards the head and back; the other arm hangs
    and sways; the body sways gently with the weight shifting from foot to foot.
    ``arm``: "right" or "left".
    """
    if arm not in ("right", "left"):
        raise ValueError(f"arm must be 'right' or 'left', not {arm!r}")
    rng = None if seed is None else np.random.default_rng(seed)
    t = np.arange(n_frames) / float(fps)
    wave_hz = 1.5 * _jitter(rng, 0.15)
    phase0 = 0.0 if rng is None else rng.uniform(0.0, 2.0 * math.pi)
    wave = np.sin(2.0 * math.pi * wave_hz * t + phase0)
    sway = np.sin(2.0 * math.pi * 0.35 * t + phase0)
    waving = "r" if arm == "right" else "l"
    hanging = "l" if waving == "r" else "r"
    out = {"l": 1.0, "r": -1.0}  # abduction sign per side
    rot = {}
    # raise: abduct the upper arm to ~120 deg, flex it forwards ~20 deg, wave with the elbow
    raise_ramp = np.clip(t / 0.5, 0.0, 1.0) if rng is None else np.clip(t / rng.uniform(0.3, 0.7),
                                                                        0.0, 1.0)
    raise_ramp = 0.5 - 0.5 * np.cos(math.pi * raise_ramp)
    abduct = math.radians(120.0) * _jitter(rng, 0.08) * (0.25 + 0.75 * raise_ramp)
    rot[f"upper_arm_{waving}"] = rot_y(-out[waving] * abduct) @ rot_x(-math.radians(20.0))
    elbow = math.radians(40.0) + math.radians(25.0) * wave * raise_ramp
    # in the abducted arm's frame the elbow's hinge axis is the body's Y: a further abduction-way
    # turn of the forearm brings the hand towards the head (flexion)
    rot[f"forearm_{waving}"] = rot_y(-out[waving] * elbow)
    rot[f"upper_arm_{hanging}"] = rot_y(-out[hanging] * math.radians(8.0)) @ rot_x(
        -math.radians(4.0) * sway)
    rot[f"forearm_{hanging}"] = rot_x(-math.radians(12.0) - math.radians(4.0) * sway)
    shift = math.radians(2.5) * sway
    for side in ("l", "r"):
        rot[f"thigh_{side}"] = rot_y(-out[side] * math.radians(4.0) + shift) @ rot_x(
            -math.radians(3.0))
        rot[f"shin_{side}"] = rot_x(math.radians(5.0))
    rot["pelvis"] = rot_y(-0.6 * shift)
    rot["spine"] = rot_y(1.2 * shift) @ rot_x(math.radians(2.0))
    rot["head"] = rot_y(-out[waving] * math.radians(6.0) * raise_ramp) @ rot_x(
        math.radians(3.0) * sway)
    heading = np.full(n_frames, math.radians(heading_deg))
    root = np.zeros((n_frames, 3))
    root[:, :2] = start_xy
    root[:, 2] = REST_POSE_UNIT["pelvis"][2] * height_m
    xyz = forward_kinematics(rot, root, heading, height_m=height_m)
    return _stand_on_floor(xyz, height_m)


def _run_on_floor(xyz, stance, fps, height_m):
    """Lift each frame so the stance ankle is at ankle height; fly ballistically in between.

    stance: (F, 2) bool, the left and right foot on the floor. A stance frame gets the offset
    dz = h_ankle - z_stance_ankle; a flight frame (no foot down) between stance frames a and b
    gets dz(t) = dz_a + (dz_b - dz_a) (t - t_a) / (t_b - t_a) + g (t - t_a) (t_b - t) / 2, the
    parabola of free fall (dz'' = -g) through both; no ankle ever goes below ankle height.
    """
    ankle_z = xyz[:, [JOINT_INDEX["ankle_l"], JOINT_INDEX["ankle_r"]], 2]
    floor_z = ANKLE_HEIGHT_UNIT * height_m
    down = stance.any(axis=1)
    on_floor = np.where(stance, ankle_z, np.inf).min(axis=1)
    dz = np.where(down, floor_z - on_floor, 0.0)
    t = np.arange(len(xyz)) / float(fps)
    stance_frames = np.flatnonzero(down)
    for k in np.flatnonzero(~down):
        before, after = stance_frames[stance_frames < k], stance_frames[stance_frames > k]
        if before.size and after.size:
            a, b = before[-1], after[0]
            share = (t[k] - t[a]) / (t[b] - t[a])
            dz[k] = (dz[a] + share * (dz[b] - dz[a])
                     + 0.5 * GRAVITY_MPS2 * (t[k] - t[a]) * (t[b] - t[k]))
        elif before.size or after.size:
            dz[k] = dz[before[-1]] if before.size else dz[after[0]]
        else:
            dz[k] = floor_z - ankle_z[k].min()
    # the feet never sink into the floor: dz >= h_ankle - min(z_ankle_l, z_ankle_r)
    dz = np.maximum(dz, floor_z - ankle_z.min(axis=1))
    out = xyz.copy()
    out[:, :, 2] += dz[:, None]
    return out


def run_motion(n_frames, *, fps=30.0, height_m=1.75, speed_mps=3.0, turn_deg_per_s=0.0,
               start_xy=(0.0, 0.0), heading_deg=0.0, duty_factor=0.38, seed=None):
    """A running gait with a flight phase: (n_frames, 16, 3) float64 world joints, metres.

    Each foot is on the floor for ``duty_factor`` (< 0.5) of its stride, centred on the thigh's
    mid-swing backwards, so twice per stride neither foot touches and the body flies
    ballistically (see _run_on_floor). Against a walk: more hip flexion, the knee flexed ~40 deg
    in stance and ~100 deg in swing, the elbows held at ~85 deg with a stronger arm swing, the
    trunk leaning ~9 deg forwards. Cadence ~2.8 steps/s at 3 m/s for a 1.75 m person. The
    runner starts at ``start_xy`` facing ``heading_deg`` (0: world -Y), runs at ``speed_mps`` and
    turns at ``turn_deg_per_s``; ``seed`` (int) varies cadence, amplitudes and phase a little.
    """
    if not 0.1 <= duty_factor < 0.5:
        raise ValueError(f"duty_factor must be in [0.1, 0.5) for a flight phase, not {duty_factor}")
    rng = None if seed is None else np.random.default_rng(seed)
    t = np.arange(n_frames) / float(fps)
    stride_hz = 1.4 * _jitter(rng, 0.06) * (max(speed_mps, 1.0) / 3.0) ** 0.3 \
        * math.sqrt(1.75 / height_m)
    phase0 = 0.0 if rng is None else rng.uniform(0.0, 2.0 * math.pi)
    phase_l = 2.0 * math.pi * stride_hz * t + phase0
    phase_r = phase_l + math.pi
    hip_amp = math.radians(30.0) * _jitter(rng, 0.1) * min(1.3, (speed_mps / 3.0) ** 0.5)
    hip_mean = math.radians(14.0)
    rot = {}
    stance = np.zeros((n_frames, 2), dtype=bool)
    for column, (side, phase) in enumerate((("l", phase_l), ("r", phase_r))):
        out = 1.0 if side == "l" else -1.0  # abduction sign: the left limb goes to +X
        # hip flexion peaks at phase pi/2 (foot forward), extension at 3 pi/2 (foot behind)
        hip_flex = hip_mean + hip_amp * np.sin(phase)
        # stance: |phase - pi| < duty pi (mod 2 pi), from foot strike to toe-off
        stance[:, column] = np.cos(phase - math.pi) > math.cos(duty_factor * math.pi)
        swing_knee = math.radians(92.0) * _jitter(rng, 0.1)
        knee = (math.radians(12.0) + math.radians(28.0) * _bump(phase, math.pi, 4.0)
                + swing_knee * _bump(phase, -0.2, 2.0))
        rot[f"thigh_{side}"] = rot_y(-out * math.radians(2.0)) @ rot_x(-hip_flex)
        rot[f"shin_{side}"] = rot_x(knee)
        arm_amp = math.radians(34.0) * _jitter(rng, 0.15)
        shoulder_flex = math.radians(8.0) - arm_amp * np.sin(phase)
        elbow_flex = math.radians(85.0) + math.radians(12.0) * np.sin(phase + 0.5)
        rot[f"upper_arm_{side}"] = rot_y(-out * math.radians(12.0)) @ rot_x(-shoulder_flex)
        rot[f"forearm_{side}"] = rot_x(-elbow_flex)
    twist = math.radians(8.0) * np.sin(phase_l)
    rot["pelvis"] = rot_z(-twist) @ rot_y(math.radians(3.0) * np.sin(2.0 * phase_l + 0.6))
    lean = math.radians(9.0) * _jitter(rng, 0.3)
    rot["spine"] = rot_x(lean) @ rot_z(1.5 * twist)
    rot["neck"] = rot_x(-0.6 * lean)
    rot["head"] = rot_z(-0.5 * twist)
    xyz = _travel(rot, t, fps=fps, height_m=height_m, speed_mps=speed_mps,
                  turn_deg_per_s=turn_deg_per_s, start_xy=start_xy, heading_deg=heading_deg)
    return _run_on_floor(xyz, stance, fps, height_m)


MOTIONS = {"walk": walk_motion, "wave": wave_motion, "run": run_motion}
