"""Retargeting maths: VidMocap joint motion onto any armature, rotations relative to rest poses.

Conventions (those of Blender's armatures, but nothing here imports Blender):
- A rig's bones are given parents-first. ``rest[b]`` (4x4) is the bone's rest matrix in armature
  space (Blender's ``Bone.matrix_local``): its columns are the bone's X, Y (along the bone, head to
  tail) and Z axes and its head; ``basis[b]`` (4x4) is the pose relative to the rest
  (``PoseBone.matrix_basis``) and the posed armature-space matrix is
      pose[b] = pose[parent] @ rest[parent]^-1 @ rest[b] @ basis[b]                     (R1)
  (``rest[b] @ basis[b]`` for a root bone).
- World space is metres, Z up; the armature object's matrix ``world`` takes armature space to
  world space (rotation, uniform scale, translation).

The source is the 16-joint VidMocap skeleton, as world joint positions (F, 16, 3). Its motion is
written as one world-space rotation per slot and frame (``core.retarget.bone_mapping.SLOTS``):
      D_slot(f) = R_slot(f) R_slot(rest)^-1                                             (R2)
The pelvis and the spine, whose whole frame the joints give (hip line, shoulder line), drive the
target bone t mapped to them by
      R_t(f) = D_s(f) G_t R_t(rest)                                                     (R3)
where G_t poses the target's rest into the source's rest: each bone turns with its parent, then
takes the shortest turn onto the source bone's rest direction (``rest_alignment``; for the
pelvis only the turn about Z that makes the target face the source's way). Every other mapped bone (neck, head, limbs) is carried by
its target parent's motion Q_parent(f) = R_parent(f) R_parent(rest)^-1, then takes the shortest
turn onto its source bone's direction d_s(f):
      R_t(f) = swing(Q_parent(f) d_t, d_s(f)) Q_parent(f) R_t(rest)                     (R5)
So each target bone points where its source bone points whatever its own rest pose (T-pose,
A-pose) and roll: rolls only ride along (R_t(rest) on the right), and a limb's rotation relative
to its parent is a pure swing, never a twist about its own axis. The clavicles, whose rest
direction depends on where a skeleton starts them (the VidMocap one at the mid-chest joint),
instead repeat the source clavicle's turn against its parent, D_parent(f)^-1 D_s(f):
      R_t(f) = Q_parent(f) D_parent(f)^-1 D_s(f) R_t(rest)                               (R6)
The root bone moves by the source pelvis's displacement times the scale
      s = h_target / h_source,   h = height of the head bone's head above the ankles       (R4)
"""

from dataclasses import dataclass

import numpy as np

from ..errors import VidmocapError
from ..body import BONES, JOINT_INDEX, JOINTS, REST_POSE_UNIT

# Slot parents (the body's hierarchy; "pelvis" is the root): for the position-based source
# rotations a bone first turns with its parent, then swings the rest of the way (so twist comes
# down the chain from the torso's frames).
SLOT_PARENT = {
    "spine": None, "neck": "spine", "head": "neck",
    "clavicle_l": "spine", "upper_arm_l": "clavicle_l", "forearm_l": "upper_arm_l",
    "clavicle_r": "spine", "upper_arm_r": "clavicle_r", "forearm_r": "upper_arm_r",
    "hip_l": "pelvis", "thigh_l": "hip_l", "shin_l": "thigh_l",
    "hip_r": "pelvis", "thigh_r": "hip_r", "shin_r": "thigh_r",
}
_BONE_JOINTS = {name: (head, tail) for name, head, tail in BONES}


def slot_depth(slot):
    """How many slots lie above ``slot`` in the body's hierarchy (0 for the pelvis)."""
    depth = 0
    while slot != "pelvis":
        slot = SLOT_PARENT[slot] or "pelvis"   # the spine's frame is its own; it sits on the pelvis
        depth += 1
    return depth


def normalize(v):
    """Unit vectors along the last axis of ``v`` (..., 3); zero vectors stay zero."""
    v = np.asarray(v, dtype=np.float64)
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.divide(v, n, out=np.zeros_like(v), where=n > 1e-12)


def swing_rotation(a, b):
    """Shortest rotation taking direction ``a`` onto direction ``b``: (..., 3, 3) float64.

    a, b: (..., 3), any length. Rodrigues with v = a x b, c = a . b:
    R = I + [v]x + [v]x^2 / (1 + c); for opposite directions, a half turn about an axis
    perpendicular to ``a``.
    """
    a = normalize(a)
    b = normalize(b)
    a, b = np.broadcast_arrays(a, b)
    v = np.cross(a, b)
    c = np.sum(a * b, axis=-1)
    vx = np.zeros(a.shape[:-1] + (3, 3))
    vx[..., 0, 1], vx[..., 0, 2] = -v[..., 2], v[..., 1]
    vx[..., 1, 0], vx[..., 1, 2] = v[..., 2], -v[..., 0]
    vx[..., 2, 0], vx[..., 2, 1] = -v[..., 1], v[..., 0]
    opposite = c < -1.0 + 1e-9
    k = 1.0 / np.where(opposite, 1.0, 1.0 + c)
    out = np.eye(3) + vx + (vx @ vx) * k[..., None, None]
    if np.any(opposite):
        # half turn about u perpendicular to a: R = 2 u u^T - I
        helper = np.where(np.abs(a[..., :1]) < 0.9, [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
        u = normalize(np.cross(a, helper))
        half = 2.0 * u[..., :, None] * u[..., None, :] - np.eye(3)
        out = np.where(opposite[..., None, None], half, out)
    return out


def frame_from_axes(primary, secondary, *, primary_axis):
    """Right-handed orthonormal frames (..., 3, 3) (axes as columns).

    primary_axis "y": Y along ``primary``, X along ``secondary`` made perpendicular to it.
    primary_axis "x": X along ``primary``, Z along ``secondary`` made perpendicular to it.
    """
    p = normalize(primary)
    s = np.asarray(secondary, dtype=np.float64)
    # Gram-Schmidt: s_perp = s - (s . p) p
    s_perp = normalize(s - np.sum(s * p, axis=-1, keepdims=True) * p)
    if primary_axis == "y":
        x, y = s_perp, p
        z = np.cross(x, y)
    elif primary_axis == "x":
        x, z = p, s_perp
        y = np.cross(z, x)
    else:
        raise ValueError(primary_axis)
    return np.stack([x, y, z], axis=-1)


def rest_joints(height_m=1.0):
    """The VidMocap rest pose (16, 3) float64, metres, feet on Z = 0, facing -Y."""
    return height_m * np.array([REST_POSE_UNIT[name] for name in JOINTS], dtype=np.float64)


def _torso_frames(joints):
    """Pelvis frames (X to the left, Z up the spine) and spine frames (Y up the spine, X to the
    left shoulder): two (..., 3, 3) arrays from joints (..., 16, 3)."""
    j = JOINT_INDEX
    up = joints[..., j["chest"], :] - joints[..., j["pelvis"], :]
    hips = joints[..., j["hip_l"], :] - joints[..., j["hip_r"], :]
    shoulders = joints[..., j["shoulder_l"], :] - joints[..., j["shoulder_r"], :]
    pelvis = frame_from_axes(hips, up, primary_axis="x")
    spine = frame_from_axes(up, shoulders, primary_axis="y")
    return pelvis, spine


def joint_deltas(joints, rest):
    """Source motion as world rotations from the rest pose (R2), one per slot.

    joints: (F, 16, 3) world joints, metres; rest: (16, 3) the same skeleton at rest.
    Returns {slot: (F, 3, 3)}. Pelvis and spine take their whole frame from the joints (hip line,
    shoulder line); every other bone turns with its parent slot, then swings onto its direction.
    """
    joints = np.asarray(joints, dtype=np.float64)
    rest = np.asarray(rest, dtype=np.float64)
    if joints.ndim != 3 or joints.shape[1:] != (len(JOINTS), 3):
        raise VidmocapError(f"joints must be (frames, {len(JOINTS)}, 3), not {joints.shape}")
    pelvis_now, spine_now = _torso_frames(joints)
    pelvis_rest, spine_rest = _torso_frames(rest)
    # D = F(f) F(rest)^T for the two frames the joints fully determine
    deltas = {"pelvis": pelvis_now @ pelvis_rest.T, "spine": spine_now @ spine_rest.T}
    for name, _head, _tail in BONES:
        if name in deltas:
            continue
        head, tail = _BONE_JOINTS[name]
        rest_dir = rest[JOINT_INDEX[tail]] - rest[JOINT_INDEX[head]]
        now_dir = joints[:, JOINT_INDEX[tail]] - joints[:, JOINT_INDEX[head]]
        parent = deltas[SLOT_PARENT[name]]
        # D_b = swing(D_parent r_b, d_b(f)) D_parent
        carried = parent @ rest_dir
        deltas[name] = swing_rotation(carried, now_dir) @ parent
    return deltas


@dataclass
class Rig:
    """An armature in numbers.

    names: bone names, parents first; parents: (B,) int, index of the parent bone or -1;
    rest: (B, 4, 4) float64 rest matrices in armature space (Bone.matrix_local);
    lengths: (B,) float64 bone lengths, armature units; world: (4, 4) object matrix.
    """
    names: tuple
    parents: np.ndarray
    rest: np.ndarray
    lengths: np.ndarray
    world: np.ndarray

    def index(self, name):
        return self.names.index(name)


def _object_rotation_scale(world):
    linear = np.asarray(world, dtype=np.float64)[:3, :3]
    scale = np.cbrt(abs(np.linalg.det(linear)))
    if scale < 1e-12:
        raise VidmocapError("the armature object has zero scale")
    return linear / scale, scale


def heads_tails_world(rig, pose):
    """World heads and tails (F, B, 3) of every bone, metres, from posed matrices (F, B, 4, 4)."""
    world = np.asarray(rig.world, dtype=np.float64)
    tail_local = np.array([0.0, 1.0, 0.0, 0.0])
    heads = pose[..., :, 3]
    tails = heads + (pose @ tail_local) * rig.lengths[:, None]
    return (heads[..., :3] @ world[:3, :3].T + world[:3, 3],
            tails[..., :3] @ world[:3, :3].T + world[:3, 3])


def rest_world(rig):
    """World heads, tails (B, 3) and rotations (B, 3, 3) of the rest pose."""
    heads, tails = heads_tails_world(rig, rig.rest[None])
    rot, _scale = _object_rotation_scale(rig.world)
    return heads[0], tails[0], rot @ rig.rest[:, :3, :3]


def source_height(rest):
    """(R4) for the VidMocap skeleton: the neck joint (the head bone's head) above the ankles."""
    j = JOINT_INDEX
    return float(rest[j["neck"], 2] - 0.5 * (rest[j["ankle_l"], 2] + rest[j["ankle_r"], 2]))


def target_height(rig, mapping):
    """(R4) for a target: its head bone's head (or neck bone's tail) above its shins' tails."""
    heads, tails, _rot = rest_world(rig)
    if mapping.get("head"):
        top = heads[rig.index(mapping["head"])][2]
    elif mapping.get("neck"):
        top = tails[rig.index(mapping["neck"])][2]
    else:
        raise VidmocapError("bone mapping: map 'head' or 'neck' so the target's height is known")
    ankles = [tails[rig.index(mapping[s])][2] for s in ("shin_l", "shin_r")]
    height = top - float(np.mean(ankles))
    if height <= 0:
        raise VidmocapError("bone mapping: the target's head is not above its ankles at rest")
    return float(height)


@dataclass
class Retargeted:
    """Result of ``retarget``.

    basis: (F, B, 4, 4) pose bases to key; pose: (F, B, 4, 4) posed armature-space matrices;
    keyed: indices of the bones that move (mapped bones); root: index of the bone that carries
    the root motion; root_head: (F, 3) its head's world path, metres; scale: s of (R4);
    world_rotations: {bone index: (F, 3, 3)} the target rotations of (R3), (R5) and (R6).
    """
    basis: np.ndarray
    pose: np.ndarray
    keyed: tuple
    root: int
    root_head: np.ndarray
    scale: float
    world_rotations: dict


def _solve_bases(rig, world_rotations, root, root_head_world):
    """Pose bases that give mapped bones their world rotations and the root bone its head.

    Unmapped bones keep basis = I (they follow their parents rigidly). For a mapped bone with
    A = pose[parent] rest[parent]^-1 rest[b] (what it would be with basis I), (R1) gives
    basis = A^-1 M, M its wanted armature-space matrix; only the root gets a translation.
    """
    n_frames = root_head_world.shape[0]
    n_bones = len(rig.names)
    obj_rot, obj_scale = _object_rotation_scale(rig.world)
    world = np.asarray(rig.world, dtype=np.float64)
    basis = np.broadcast_to(np.eye(4), (n_frames, n_bones, 4, 4)).copy()
    pose = np.empty_like(basis)
    inv_rest = np.linalg.inv(rig.rest)
    for b, p in enumerate(rig.parents):
        a = (np.broadcast_to(rig.rest[b], (n_frames, 4, 4)) if p < 0
             else pose[:, p] @ inv_rest[p] @ rig.rest[b])
        if b in world_rotations:
            a_rot = a[:, :3, :3]
            # armature-space rotation M = W_rot^T R_world; basis rotation = A_rot^T M
            m_rot = obj_rot.T @ world_rotations[b]
            basis[:, b, :3, :3] = np.swapaxes(a_rot, 1, 2) @ m_rot
            if b == root:
                # head in armature space = W^-1 head_world; basis translation = A_rot^T (h - a_t)
                head_arm = (root_head_world - world[:3, 3]) @ obj_rot / obj_scale
                basis[:, b, :3, 3] = np.einsum("fji,fj->fi", a_rot, head_arm - a[:, :3, 3])
        pose[:, b] = a @ basis[:, b]
    return basis, pose


def rest_alignment(rig, mapping, rest):
    """G_t of (R3) for every target bone: (B, 3, 3) world rotations posing the target's rest
    into the source's rest, parents first,
        G_t = swing(G_parent d_t, d_source) G_parent   (a mapped bone: carried, then swung)
        G_t = G_parent                                 (unmapped: follows its parent)
    with d the rest directions (world), so a bone never twists against its parent. At the roots
    G is the turn about Z that faces the target the way the source faces (forward = hip line x
    up), so a rig that stands facing +Y walks forwards too."""
    slot_of = {bone: slot for slot, bone in mapping.items() if bone}
    heads, _tails, rest_rot = rest_world(rig)
    up = np.array([0.0, 0.0, 1.0])
    # forward = (left hip - right hip) x up, on the floor plane
    target_hips = heads[rig.index(mapping["thigh_l"])] - heads[rig.index(mapping["thigh_r"])]
    source_hips = rest[JOINT_INDEX["hip_l"]] - rest[JOINT_INDEX["hip_r"]]
    target_forward, source_forward = np.cross(target_hips, up), np.cross(source_hips, up)
    facing = swing_rotation(target_forward * [1.0, 1.0, 0.0], source_forward * [1.0, 1.0, 0.0])
    out = np.empty((len(rig.names), 3, 3))
    for b, p in enumerate(rig.parents):
        parent = facing if p < 0 else out[p]
        slot = slot_of.get(rig.names[b])
        if slot is None or slot == "pelvis":
            out[b] = parent
            continue
        head, tail = _BONE_JOINTS[slot]
        source_dir = rest[JOINT_INDEX[tail]] - rest[JOINT_INDEX[head]]
        out[b] = swing_rotation(parent @ rest_rot[b][:, 1], source_dir) @ parent
    return out


# Bones whose rest direction depends on where a skeleton puts their head rather than on a pose
# (the VidMocap clavicle starts at the mid-chest joint, a rig's at the top of the sternum): they
# copy the source's motion relative to its parent (R6) instead of its direction (R5).
RELATIVE_SLOTS = ("clavicle_l", "clavicle_r")


def target_rotations(joints, rest, rig, mapping):
    """World rotations (F, 3, 3) of the mapped target bones, {bone index: array}, parents first.

    Pelvis and spine by (R3); clavicles by (R6): their parent's motion, then the source
    clavicle's turn against its parent; every other mapped bone by (R5): carried by its parent's
    motion, then swung onto its source bone's direction.
    """
    deltas = joint_deltas(joints, rest)
    alignment = rest_alignment(rig, mapping, rest)
    _heads, _tails, rest_rot = rest_world(rig)
    slot_of = {bone: slot for slot, bone in mapping.items() if bone}
    n_frames = joints.shape[0]
    motion = np.empty((n_frames, len(rig.names), 3, 3))   # Q_b(f) = R_b(f) R_b(rest)^T
    out = {}
    for b, p in enumerate(rig.parents):
        parent_motion = np.broadcast_to(np.eye(3), (n_frames, 3, 3)) if p < 0 else motion[:, p]
        slot = slot_of.get(rig.names[b])
        if slot is None:
            motion[:, b] = parent_motion
            continue
        if slot in ("pelvis", "spine"):
            # (R3): R_t(f) = D_s(f) G_t R_t(rest)
            rotation = deltas[slot] @ (alignment[b] @ rest_rot[b])
        elif slot in RELATIVE_SLOTS:
            # (R6): R_t(f) = Q_parent(f) D_parent(f)^T D_s(f) R_t(rest)
            relative = np.swapaxes(deltas[SLOT_PARENT[slot]], -1, -2) @ deltas[slot]
            rotation = parent_motion @ relative @ rest_rot[b]
        else:
            head, tail = _BONE_JOINTS[slot]
            carried = parent_motion @ rest_rot[b]
            # (R5): R_t(f) = swing(Q_parent(f) d_t, d_s(f)) Q_parent(f) R_t(rest)
            rotation = swing_rotation(carried[..., 1], joints[:, JOINT_INDEX[tail]]
                                      - joints[:, JOINT_INDEX[head]]) @ carried
        out[b] = rotation
        motion[:, b] = rotation @ rest_rot[b].T
    return out


def retarget(joints, rest, rig, mapping, *, in_place=False, legs_cleaner=None):
    """Move the target ``rig`` like the source joints.

    joints: (F, 16, 3) source world joints, metres; rest: (16, 3) the source skeleton at rest
    (same units, feet on its floor); rig: the target Rig; mapping: {slot: target bone or ""}
    (see core.retarget.bone_mapping; pelvis, thighs and shins and the head or neck must be mapped).
    in_place: drop the root's horizontal travel (its height and all rotations are kept).
    legs_cleaner: optional callable (hips, knees, ankles) -> (knees, ankles), each (F, 2, 3)
    world metres (left, right), applied to the target's legs (foot contact, see
    core.retarget.foot_contact.leg_cleaner); the thighs and shins are swung onto the cleaned positions.
    """
    joints = np.asarray(joints, dtype=np.float64)
    rest = np.asarray(rest, dtype=np.float64)
    missing = [m for m in mapping.values() if m and m not in rig.names]
    if missing:
        raise VidmocapError(f"bone mapping: the target has no bone {missing[0]!r}")
    for slot in ("pelvis", "thigh_l", "thigh_r", "shin_l", "shin_r"):
        if not mapping.get(slot):
            raise VidmocapError(f"bone mapping: slot {slot!r} is not mapped to a target bone")
    rest_heads, _rest_tails, rest_rot = rest_world(rig)
    scale = target_height(rig, mapping) / source_height(rest)
    world_rotations = target_rotations(joints, rest, rig, mapping)
    root = rig.index(mapping["pelvis"])
    pelvis = JOINT_INDEX["pelvis"]
    # the root's head moves by s (p(f) - p(rest)); in place keeps only the vertical part
    travel = scale * (joints[:, pelvis] - rest[pelvis])
    if in_place:
        travel[:, :2] = 0.0
    root_head = rest_heads[root] + travel
    basis, pose = _solve_bases(rig, world_rotations, root, root_head)
    if legs_cleaner is not None:
        world_rotations = _clean_legs(rig, mapping, pose, world_rotations, legs_cleaner)
        basis, pose = _solve_bases(rig, world_rotations, root, root_head)
    keyed = tuple(sorted(world_rotations))
    return Retargeted(basis=basis, pose=pose, keyed=keyed, root=root, root_head=root_head,
                      scale=float(scale), world_rotations=world_rotations)


def _clean_legs(rig, mapping, pose, world_rotations, legs_cleaner):
    heads, tails = heads_tails_world(rig, pose)
    thighs = [rig.index(mapping[f"thigh_{s}"]) for s in "lr"]
    shins = [rig.index(mapping[f"shin_{s}"]) for s in "lr"]
    hips, knees, ankles = heads[:, thighs], heads[:, shins], tails[:, shins]
    new_knees, new_ankles = legs_cleaner(hips, knees, ankles)
    out = dict(world_rotations)
    for side in range(2):
        thigh, shin = thighs[side], shins[side]
        # swing each leg bone from its old direction onto the cleaned one (roll untouched)
        turn_thigh = swing_rotation(knees[:, side] - hips[:, side],
                                    new_knees[:, side] - hips[:, side])
        turn_shin = swing_rotation(ankles[:, side] - knees[:, side],
                                   new_ankles[:, side] - new_knees[:, side])
        out[thigh] = turn_thigh @ world_rotations[thigh]
        out[shin] = turn_shin @ world_rotations[shin]
    return out


def _hip_centre(points):
    return 0.5 * (points[..., JOINT_INDEX["hip_l"], :] + points[..., JOINT_INDEX["hip_r"], :])


def scaled_source(joints, rest, rig, mapping, *, in_place=False):
    """Where a target of the source's proportions would put the joints: the source joints
    (F, 16, 3) mapped by x -> c_target + s (x - c_source), c the rest hip centre (the middle of
    the thighs' heads on the target), s of (R4); the horizontal travel removed when in place."""
    joints = np.asarray(joints, dtype=np.float64)
    rest_heads, _tails, _rot = rest_world(rig)
    scale = target_height(rig, mapping) / source_height(rest)
    centre = 0.5 * (rest_heads[rig.index(mapping["thigh_l"])]
                    + rest_heads[rig.index(mapping["thigh_r"])])
    out = centre + scale * (joints - _hip_centre(rest))
    if in_place:
        pelvis = JOINT_INDEX["pelvis"]
        out[:, :, :2] -= scale * (joints[:, pelvis:pelvis + 1, :2] - rest[pelvis, :2])
    return out


def effector_positions(rig, mapping, pose):
    """World positions (F, 4, 3) of the target's wrists and ankles (forearm and shin tails),
    order wrist_l, wrist_r, ankle_l, ankle_r."""
    _heads, tails = heads_tails_world(rig, pose)
    bones = [rig.index(mapping[s]) for s in ("forearm_l", "forearm_r", "shin_l", "shin_r")]
    return tails[:, bones]


EFFECTOR_JOINTS = ("wrist_l", "wrist_r", "ankle_l", "ankle_r")


def rest_matrix(head, tail, roll=0.0):
    """A rest matrix (4, 4) for a bone from ``head`` to ``tail`` turned by ``roll`` radians about
    its own axis: Y along the bone, X and Z from the shortest turn of +Y onto it (for rigs built
    outside Blender; Blender's own rolls differ only by a constant turn about Y)."""
    head = np.asarray(head, dtype=np.float64)
    axis = np.asarray(tail, dtype=np.float64) - head
    c, s = np.cos(roll), np.sin(roll)
    # R = swing(+Y -> axis) R_y(roll)
    roll_y = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    out = np.eye(4)
    out[:3, :3] = swing_rotation(np.array([0.0, 1.0, 0.0]), axis) @ roll_y
    out[:3, 3] = head
    return out


def rig_from_bones(bones, *, world=None):
    """A Rig from [(name, parent name or None, head (3,), tail (3,), roll radians)], parents
    first; heads and tails in armature space."""
    names = tuple(b[0] for b in bones)
    parents = np.array([-1 if b[1] is None else names.index(b[1]) for b in bones], dtype=int)
    if np.any(parents >= np.arange(len(names))):
        raise VidmocapError("rig: every bone must come after its parent")
    rest = np.stack([rest_matrix(b[2], b[3], b[4]) for b in bones])
    lengths = np.array([np.linalg.norm(np.subtract(b[3], b[2])) for b in bones])
    return Rig(names=names, parents=parents, rest=rest, lengths=lengths,
               world=np.eye(4) if world is None else np.asarray(world, dtype=np.float64))
