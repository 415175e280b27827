"""core.retarget.bvh.write_bvh: a BVH whose forward kinematics gives back the skeleton."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from core.retarget.bvh import Z_UP_TO_Y_UP, write_bvh
from core.errors import VidmocapError
from core.io.formats import Skeleton3D
from core.body import JOINT_INDEX, JOINTS, bone_lengths
from core.sample import walk_motion


def _read_bvh(path):
    """A small BVH reader: (joint names, parents, offsets, channel counts, motion (F, C))."""
    names, parents, offsets, channels = [], [], [], []
    stack, lines = [], open(path, encoding="utf-8").read().split("\n")
    i = 0
    while not lines[i].startswith("MOTION"):
        words = lines[i].split()
        if words and words[0] in ("ROOT", "JOINT", "End"):
            names.append(words[1] if words[0] != "End" else f"end_of_{names[stack[-1]]}")
            parents.append(stack[-1] if stack else -1)
            channels.append(0)
            stack.append(len(names) - 1)
        elif words and words[0] == "OFFSET":
            offsets.append([float(v) for v in words[1:4]])
        elif words and words[0] == "CHANNELS":
            channels[-1] = int(words[1])
        elif words and words[0] == "}":
            stack.pop()
        i += 1
    frames = int(lines[i + 1].split()[1])
    motion = np.array([[float(v) for v in line.split()] for line in lines[i + 3:i + 3 + frames]])
    return names, parents, np.array(offsets), channels, motion


def _forward_kinematics(names, parents, offsets, channels, values):
    position, rotation, k = {}, {}, 0
    for j, name in enumerate(names):
        parent = parents[j]
        local = np.eye(3)
        if channels[j] == 6:
            root, angles = values[k:k + 3], values[k + 3:k + 6]
        elif channels[j] == 3:
            angles = values[k:k + 3]
        if channels[j]:
            local = Rotation.from_euler("ZXY", angles, degrees=True).as_matrix()
        k += channels[j]
        if parent < 0:
            position[j], rotation[j] = np.asarray(root), local
        else:
            position[j] = position[parent] + rotation[parent] @ offsets[j]
            rotation[j] = rotation[parent] @ local
    return position


def test_bvh_round_trip(tmp_path):
    world = walk_motion(12, fps=30.0, height_m=1.75, seed=1)
    lengths = bone_lengths(1.75)
    skeleton = Skeleton3D(frames=np.arange(1, 13), xyz=world, focal_px=900.0,
                          principal_point=np.array([479.5, 269.5]),
                          extra={"bone_lengths": lengths})
    path = tmp_path / "walk.bvh"
    write_bvh(str(path), skeleton, fps=30.0)
    names, parents, offsets, channels, motion = _read_bvh(path)
    assert motion.shape == (12, 6 + 3 * 10)
    assert names[0] == "pelvis"
    # the tails of single-child chains: the name of a joint's end site is "end_of_<joint>"
    where = {name: i for i, name in enumerate(names)}
    for name, tail in (("neck", "head_top"), ("elbow_l", "wrist_l"), ("elbow_r", "wrist_r"),
                       ("knee_l", "ankle_l"), ("knee_r", "ankle_r")):
        where[tail] = where[f"end_of_{name}"]
    errors = []
    for t in range(12):
        position = _forward_kinematics(names, parents, offsets, channels, motion[t])
        truth = world[t] @ Z_UP_TO_Y_UP.T
        errors.append([np.linalg.norm(position[where[j]] - truth[JOINT_INDEX[j]]) for j in JOINTS])
    errors = np.array(errors)
    assert errors[:, JOINT_INDEX["pelvis"]].max() < 1e-4
    # joints with several children (pelvis, chest) are fitted, the chains below follow exactly
    assert errors.mean() < 0.02
    assert errors.max() < 0.06


def test_bvh_rejects_bad_input(tmp_path):
    skeleton = Skeleton3D(frames=np.arange(1, 3), xyz=np.full((2, 16, 3), np.nan), focal_px=900.0,
                          principal_point=np.zeros(2))
    with pytest.raises(VidmocapError):
        write_bvh(str(tmp_path / "x.bvh"), skeleton, fps=30.0)
    assert not (tmp_path / "x.bvh").exists()
    with pytest.raises(VidmocapError):
        write_bvh(str(tmp_path / "y.bvh"), skeleton, fps=0.0)
