"""Retargeting and foot-contact benchmark on the walking and running clips of ../shared/bench.

    python benchmarks/retarget.py [--clips ../shared/bench/clips] [--bvh ../shared/bench/bvh]
                                  [--out DIR]

Each clip's mannequin is driven by a BVH of ../shared/bench/bvh (SOURCES.md): walk <-
dataset-2_walk_normal_020 (frames 1-120), run-side <- dataset-2_run_normal_040 (1-100). The target
is that BVH's own character: its 22 bones with the BVH's bone lengths, stood in a T-pose (the
file's own rest pose has every bone along one axis, which no rig has); a second target is the
same character with 10 % longer legs, whose feet slide unless the clean-up pins them. The source is the clip's
ground-truth 16 joints (gt.json, world, Z up), which are that character's joints, so after
retargeting the character's wrists and ankles should land where gt.json has them:

- effector error (mm): |retargeted wrist/ankle - gt wrist/ankle| per frame; "pose" is the same
  with both sides taken relative to their hip centre (what the rotations get right or wrong,
  without the root path);
- foot sliding (mm/s, mean horizontal ankle speed between planted frames; planted = the gt ankle
  slower than 0.1 m/s and within 2 cm of its planted height) and drift (mm, the largest distance
  a planted ankle moves from where it landed), for the retargeted character without and with
  the foot-contact clean-up (which detects contacts itself, on the retargeted legs), and for gt;
- penetration (mm): how far the ankles go below the planted ankle height, without and with.

``run_retarget(case_dir, bvh_dir, out_dir) -> rows`` returns one row (a dict) per target and
writes OUT/NAME.retarget.json; core only (no Blender).
"""

import argparse
import json
import os
import sys

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if REPO not in sys.path:
    sys.path.insert(0, REPO)

from core.retarget import foot_contact as fc  # noqa: E402
from core.retarget import maths as rt  # noqa: E402
from core.retarget.bone_mapping import auto_map  # noqa: E402
from core.errors import VidmocapError  # noqa: E402
from core.body import BONES, JOINT_INDEX, JOINTS, REST_POSE_UNIT  # noqa: E402

# clip -> (BVH file, first BVH frame (1-based), frame step), from ../shared/bench/bvh/SOURCES.md
SOURCES = {"walk": ("dataset-2_walk_normal_020.bvh", 1, 1),
           "run-side": ("dataset-2_run_normal_040.bvh", 1, 1)}
BVH_UNIT_M = 0.01  # the Bandai Namco files are in centimetres

# T-pose bone directions (facing -Y, the character's left is +X, Z up) of the Bandai skeleton
_UP, _DOWN, _FORWARD = (0.0, 0.0, 1.0), (0.0, 0.0, -1.0), (0.0, -1.0, 0.0)
_T_POSE = {"joint_Root": _UP, "Hips": _UP, "Spine": _UP, "Chest": _UP, "Neck": _UP, "Head": _UP}
for _side, _x in (("L", 1.0), ("R", -1.0)):
    _T_POSE.update({f"Shoulder_{_side}": (_x, 0.0, 0.0), f"UpperArm_{_side}": (_x, 0.0, 0.0),
                    f"LowerArm_{_side}": (_x, 0.0, 0.0), f"Hand_{_side}": (_x, 0.0, 0.0),
                    f"UpperLeg_{_side}": _DOWN, f"LowerLeg_{_side}": _DOWN,
                    f"Foot_{_side}": _FORWARD, f"Toes_{_side}": _FORWARD})


def read_bvh_hierarchy(path):
    """[(joint, parent or None, offset (3,) file units)] of a BVH's HIERARCHY, parents first
    (end sites left out)."""
    try:
        with open(path, encoding="utf-8", errors="replace") as f:
            text = f.read()
    except OSError as err:
        raise VidmocapError(f"{path}: cannot read ({err.strerror})") from None
    tokens = text.split("MOTION")[0].split()
    end_site = object()
    joints, stack, pending, i = [], [], None, 0
    while i < len(tokens):
        token = tokens[i]
        if token in ("ROOT", "JOINT"):
            pending, i = tokens[i + 1], i + 2
            continue
        if token == "End":                      # "End Site"
            pending, i = end_site, i + 2
            continue
        if token == "{":
            stack.append(pending)
        elif token == "}":
            stack.pop()
        elif token == "OFFSET":
            if stack[-1] is not end_site:
                parent = stack[-2] if len(stack) > 1 else None
                joints.append((stack[-1], parent, np.array([float(v) for v in tokens[i + 1:i + 4]])))
            i += 4
            continue
        i += 1
    if not joints:
        raise VidmocapError(f"{path}: no HIERARCHY joints found")
    return joints


LEG_JOINTS = ("LowerLeg_L", "Foot_L", "LowerLeg_R", "Foot_R")  # offsets that set leg length
VARIANTS = (("same character", 1.0), ("legs +10%", 1.1))


def t_pose_rig(hierarchy, ankle_z, *, leg_scale=1.0):
    """The BVH's character stood in a T-pose: a core.retarget.maths.Rig in metres.

    Each joint sits at its parent joint plus its offset taken apart into the part along the
    parent bone (the offset's X, the Bandai files' bone axis; its sign flipped on the right
    side, whose axes are mirrored) and a sideways part (to the joint's own side); each bone
    points along its T-pose direction, as long as its first child's offset (5 cm for an end).
    ``ankle_z``: the height of its ankles above the floor, metres; ``leg_scale``: thighs and
    shins made this many times as long (another character than the one in the clip).
    """
    names = [name for name, _parent, _offset in hierarchy]
    offsets = {name: offset * BVH_UNIT_M * (leg_scale if name in LEG_JOINTS else 1.0)
               for name, _parent, offset in hierarchy}
    parents = {name: parent for name, parent, _offset in hierarchy}
    missing = [name for name in names if name not in _T_POSE]
    if missing:
        raise VidmocapError(f"BVH joint {missing[0]!r} has no T-pose direction")
    heads = {}
    for name in names:
        parent = parents[name]
        if parent is None:
            heads[name] = np.zeros(3)
            continue
        offset = offsets[name]
        mirrored = name.endswith("_R") and parent.endswith("_R")
        along = -offset[0] if mirrored else offset[0]
        side = 1.0 if name.endswith("_L") else -1.0 if name.endswith("_R") else 0.0
        sideways = side * float(np.hypot(offset[1], offset[2])) if side else 0.0
        heads[name] = (heads[parent] + along * np.asarray(_T_POSE[parent])
                       + sideways * np.array([1.0, 0.0, 0.0]))
    bones = []
    for name in names:
        children = [c for c in names if parents[c] == name]
        length = float(np.linalg.norm(offsets[children[0]])) if children else 0.05
        tail = heads[name] + max(length, 0.01) * np.asarray(_T_POSE[name])
        bones.append((name, parents[name], heads[name], tail, 0.0))
    rig = rt.rig_from_bones(bones)
    # stand it on the floor: its ankles (the feet's heads) at the planted ankle height
    feet = [rig.index(name) for name in names if name.startswith("Foot_")]
    rig.rest[:, 2, 3] += ankle_z - rig.rest[feet, 2, 3].mean()
    return rig


def source_rest(joints, ankle_z):
    """The VidMocap rest pose (16, 3): REST_POSE_UNIT's directions with the clip's median bone
    lengths, the ankles at ``ankle_z`` (the clip's planted ankle height, metres)."""
    unit = {k: np.asarray(v, dtype=np.float64) for k, v in REST_POSE_UNIT.items()}
    rest = {"pelvis": np.zeros(3)}
    for name, head, tail in BONES:
        length = np.median(np.linalg.norm(joints[:, JOINT_INDEX[tail]]
                                          - joints[:, JOINT_INDEX[head]], axis=1))
        rest[tail] = rest[head] + rt.normalize(unit[tail] - unit[head]) * length
    out = np.array([rest[name] for name in JOINTS])
    out[:, 2] += ankle_z - out[JOINT_INDEX["ankle_l"], 2]
    return out


PLANTED_SPEED = 0.1    # m/s: a gt ankle moving slower than this, ...
PLANTED_HEIGHT = 0.02  # m: ... and within this of its planted height, is planted


def planted_frames(ankles, fps, planted_z):
    """(F, 2) bool: the reference contacts, from the gt ankles (F, 2, 3): frames whose step to
    the next or from the previous frame is slower than PLANTED_SPEED and whose height is within
    PLANTED_HEIGHT of ``planted_z``. Stricter than the detector, which also takes the heel-off."""
    steps = np.linalg.norm(np.diff(ankles[:, :, :2], axis=0), axis=-1) * fps   # (F-1, 2)
    slow = np.zeros(ankles.shape[:2], dtype=bool)
    slow[:-1] |= steps < PLANTED_SPEED
    slow[1:] |= steps < PLANTED_SPEED
    return slow & (ankles[:, :, 2] < planted_z + PLANTED_HEIGHT)


def _ground_truth(case_dir):
    with open(os.path.join(case_dir, "gt.json"), encoding="utf-8") as f:
        gt = json.load(f)
    joints = np.array([gt["joints"][name]["xyz_world"] for name in JOINTS],
                      dtype=np.float64).transpose(1, 0, 2)
    return joints, float(gt["fps"])


def _mm(values):
    return round(float(values) * 1000.0, 1)


def _variant_row(joints, fps, hierarchy, planted, planted_z, leg_scale):
    rig = t_pose_rig(hierarchy, planted_z, leg_scale=leg_scale)
    mapping = auto_map(rig.names)
    rest = source_rest(joints, planted_z)
    effectors = [JOINT_INDEX[n] for n in rt.EFFECTOR_JOINTS]
    row = {}
    for label, cleaner in (("before", None), ("after", fc.leg_cleaner(fps, floor_z=planted_z))):
        result = rt.retarget(joints, rest, rig, mapping, legs_cleaner=cleaner)
        got = rt.effector_positions(rig, mapping, result.pose)
        error = np.linalg.norm(got - joints[:, effectors], axis=-1)
        heads, _tails = rt.heads_tails_world(rig, result.pose)
        hips = [rig.index(mapping["thigh_l"]), rig.index(mapping["thigh_r"])]
        centre_t = heads[:, hips].mean(axis=1, keepdims=True)
        centre_s = joints[:, [JOINT_INDEX["hip_l"], JOINT_INDEX["hip_r"]]].mean(axis=1,
                                                                                  keepdims=True)
        pose_error = np.linalg.norm((got - centre_t) - (joints[:, effectors] - centre_s), axis=-1)
        ankles = got[:, 2:]
        if label == "before":
            row["scale"] = round(result.scale, 4)
            row["hand_err_mm"] = _mm(error[:, :2].mean())
            row["hand_err_max_mm"] = _mm(error[:, :2].max())
            row["hand_pose_err_mm"] = _mm(pose_error[:, :2].mean())
            row["foot_err_mm"] = _mm(error[:, 2:].mean())
            row["foot_pose_err_mm"] = _mm(pose_error[:, 2:].mean())
        else:
            row["foot_err_after_mm"] = _mm(error[:, 2:].mean())
        row[f"slide_{label}_mm_s"] = _mm(fc.sliding_speed(ankles, planted, fps))
        row[f"drift_{label}_mm"] = _mm(fc.contact_drift(ankles, planted).max())
        row[f"penetration_{label}_mm"] = _mm(max(0.0, planted_z - ankles[:, :, 2].min()))
    return row


def run_retarget(case_dir, bvh_dir, out_dir):
    """Benchmark one clip (see the module docstring); returns one row per target variant."""
    name = os.path.basename(os.path.normpath(case_dir))
    if name not in SOURCES:
        raise VidmocapError(f"{case_dir}: no BVH source listed for clip {name!r}")
    bvh_file, _first, _step = SOURCES[name]
    joints, fps = _ground_truth(case_dir)
    hierarchy = read_bvh_hierarchy(os.path.join(bvh_dir, bvh_file))
    truth_ankles = joints[:, [JOINT_INDEX["ankle_l"], JOINT_INDEX["ankle_r"]]]
    planted_z = float(np.percentile(truth_ankles[:, :, 2], 5.0))
    planted = planted_frames(truth_ankles, fps, planted_z)
    detected = fc.clean_foot_contact(joints, fps).contact
    common = {"clip": name, "frames": int(joints.shape[0]), "bvh": bvh_file,
              "planted_share": round(float(planted.mean()), 3),
              "detected_share": round(float(detected.mean()), 3),
              "detected_outside_planted": round(float((detected & ~planted).sum()
                                                      / max(1, detected.sum())), 3),
              "gt_slide_mm_s": _mm(fc.sliding_speed(truth_ankles, planted, fps)),
              "gt_drift_mm": _mm(fc.contact_drift(truth_ankles, planted).max())}
    rows = []
    for variant, leg_scale in VARIANTS:
        row = dict(common, target=variant)
        row.update(_variant_row(joints, fps, hierarchy, planted, planted_z, leg_scale))
        rows.append(row)
    os.makedirs(out_dir, exist_ok=True)
    with open(os.path.join(out_dir, f"{name}.retarget.json"), "w", encoding="utf-8") as f:
        json.dump(rows, f, indent=1)
    return rows


def main(argv=None):
    shared = os.path.join(os.path.dirname(REPO), "shared", "bench")
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clips", default=os.path.join(shared, "clips"))
    parser.add_argument("--bvh", default=os.path.join(shared, "bvh"))
    parser.add_argument("--out", default=os.path.join(REPO, "benchmarks", "out"))
    args = parser.parse_args(argv)
    rows = []
    for name in SOURCES:
        rows += run_retarget(os.path.join(args.clips, name), args.bvh, args.out)
    for row in rows:
        print(json.dumps(row))
    return rows


if __name__ == "__main__":
    main()
