"""BVH export of the 16-joint skeleton, for users outside Blender.

    write_bvh(path, skeleton, *, fps)

Hierarchy (core.body.BONES): ROOT pelvis with hip_l, hip_r and chest; chest with neck
(head_top an end site), shoulder_l and shoulder_r; each limb a chain ending in an end site
(wrists, ankles). Offsets are the bone lengths (skeleton.extra["bone_lengths"], or the median
over frames) along core.body.REST_POSE_UNIT's directions, in metres, Y up (BVH's usual
axes: world (X, Y, Z) Z-up -> BVH (X, Z, -Y)). Motion: the root's position and every joint's
rotation as "Zrotation Xrotation Yrotation" degrees (R = Rz Rx Ry), the rotation that turns
each rest bone onto the reconstructed one; the world frame is skeleton.extra["world"] when
present (camera space otherwise). A bone's twist about itself is not observed by 16 points, so
single-child joints take the smallest rotation.
"""


import numpy as np
from scipy.spatial.transform import Rotation

from ..io.atomic import write_text
from ..errors import VidmocapError
from ..body import BONES, JOINT_INDEX, JOINTS, REST_POSE_UNIT, ROOT_JOINT

# world Z-up -> BVH Y-up: (x, y, z) -> (x, z, -y)
Z_UP_TO_Y_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
CHILDREN = {name: [tail for _b, head, tail in BONES if head == name] for name in JOINTS}


def _rest_offsets(lengths):
    """{joint: (3,) offset from its parent in BVH axes, metres} for every non-root joint."""
    out = {}
    for bone, head, tail in BONES:
        direction = np.subtract(REST_POSE_UNIT[tail], REST_POSE_UNIT[head])
        out[tail] = Z_UP_TO_Y_UP @ (lengths[bone] * direction / np.linalg.norm(direction))
    return out


def _smallest_rotation(a, b):
    """Rotation matrix turning unit vector a onto unit vector b (a, b: (3,))."""
    axis = np.cross(a, b)
    sine, cosine = np.linalg.norm(axis), float(np.dot(a, b))
    if sine < 1e-12:
        if cosine > 0:
            return np.eye(3)
        # half turn about any axis perpendicular to a
        other = np.eye(3)[np.argmin(np.abs(a))]
        axis = np.cross(a, other)
        return Rotation.from_rotvec(np.pi * axis / np.linalg.norm(axis)).as_matrix()
    return Rotation.from_rotvec(axis / sine * np.arctan2(sine, cosine)).as_matrix()


def _fit_rotation(rest, posed):
    """Rotation best turning rest vectors (k, 3) onto posed ones (Kabsch)."""
    u, _s, vt = np.linalg.svd(posed.T @ rest)
    d = np.sign(np.linalg.det(u @ vt))
    return u @ np.diag([1.0, 1.0, d]) @ vt


def joint_rotations(points, offsets):
    """Global rotation of every joint with children on one frame: {joint: (3, 3)}.

    points: {joint: (3,)} BVH axes; offsets: _rest_offsets. Joints with several children fit
    all their children; others turn their one rest bone onto the posed bone.
    """
    out = {}

    def visit(joint, parent_rotation):
        children = CHILDREN[joint]
        if not children:
            return
        rest = np.array([offsets[c] for c in children])
        posed = np.array([points[c] - points[joint] for c in children])
        if len(children) > 1:
            rotation = _fit_rotation(rest, posed)
        else:
            start = parent_rotation @ rest[0]
            rotation = _smallest_rotation(start / np.linalg.norm(start),
                                          posed[0] / np.linalg.norm(posed[0])) @ parent_rotation
        out[joint] = rotation
        for child in children:
            visit(child, rotation)

    visit(ROOT_JOINT, np.eye(3))
    return out


def _hierarchy_lines(offsets):
    lines = []

    def visit(joint, depth):
        pad = "  " * depth
        head = "ROOT" if joint == ROOT_JOINT else "JOINT"
        offset = np.zeros(3) if joint == ROOT_JOINT else offsets[joint]
        lines.append(f"{pad}{head} {joint}")
        lines.append(f"{pad}{{")
        lines.append(f"{pad}  OFFSET {offset[0]:.6f} {offset[1]:.6f} {offset[2]:.6f}")
        if joint == ROOT_JOINT:
            lines.append(f"{pad}  CHANNELS 6 Xposition Yposition Zposition "
                         "Zrotation Xrotation Yrotation")
        else:
            lines.append(f"{pad}  CHANNELS 3 Zrotation Xrotation Yrotation")
        for child in CHILDREN[joint]:
            if CHILDREN[child]:
                visit(child, depth + 1)
            else:
                end = offsets[child]
                lines.append(f"{pad}  End Site")
                lines.append(f"{pad}  {{")
                lines.append(f"{pad}    OFFSET {end[0]:.6f} {end[1]:.6f} {end[2]:.6f}")
                lines.append(f"{pad}  }}")
        lines.append(f"{pad}}}")

    visit(ROOT_JOINT, 0)
    return lines


# joints that carry channels, in the order the hierarchy lists them
def _channel_joints():
    order = []

    def visit(joint):
        order.append(joint)
        for child in CHILDREN[joint]:
            if CHILDREN[child]:
                visit(child)

    visit(ROOT_JOINT)
    return order


def write_bvh(path, skeleton, *, fps):
    """Write ``skeleton`` (core.io.formats.Skeleton3D) as a BVH file at ``fps`` frames per second."""
    if not (fps and np.isfinite(fps) and fps > 0):
        raise VidmocapError(f"{path}: the frame rate {fps} must be positive")
    xyz = np.asarray(skeleton.xyz, dtype=np.float64)
    if xyz.ndim != 3 or xyz.shape[1:] != (len(JOINTS), 3) or not np.isfinite(xyz).all():
        raise VidmocapError(f"{path}: the skeleton has no finite (frames, 16, 3) joints")
    world = skeleton.extra.get("world")
    if world:
        xyz = xyz @ np.asarray(world["R_cam_to_world"]).T + np.asarray(world["t_cam_to_world"])
    points_all = xyz @ Z_UP_TO_Y_UP.T
    lengths = skeleton.extra.get("bone_lengths") or {
        bone: float(np.median(np.linalg.norm(xyz[:, JOINT_INDEX[t]] - xyz[:, JOINT_INDEX[h]],
                                             axis=1))) for bone, h, t in BONES}
    offsets = _rest_offsets(lengths)
    order = _channel_joints()
    lines = ["HIERARCHY", *_hierarchy_lines(offsets), "MOTION", f"Frames: {len(xyz)}",
             f"Frame Time: {1.0 / fps:.6f}"]
    for points in points_all:
        by_name = {name: points[i] for i, name in enumerate(JOINTS)}
        rotations = joint_rotations(by_name, offsets)
        values = list(by_name[ROOT_JOINT])
        for joint in order:
            parent_rotation = np.eye(3)
            if joint != ROOT_JOINT:
                parent = next(h for _b, h, t in BONES if t == joint)
                parent_rotation = rotations[parent]
            local = parent_rotation.T @ rotations[joint]
            values.extend(Rotation.from_matrix(local).as_euler("ZXY", degrees=True))
        lines.append(" ".join(f"{v:.5f}" for v in values))
    write_text(path, "\n".join(lines) + "\n")
