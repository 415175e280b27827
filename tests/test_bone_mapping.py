"""Automatic bone mapping for the common naming schemes, checks, and JSON presets."""

import json

import pytest

from core.retarget import bone_mapping as bm
from core.errors import VidmocapError

MIXAMO = ["mixamorig:Hips", "mixamorig:Spine", "mixamorig:Spine1", "mixamorig:Spine2",
          "mixamorig:Neck", "mixamorig:Head", "mixamorig:HeadTop_End"]
for _side in ("Left", "Right"):
    MIXAMO += [f"mixamorig:{_side}{b}" for b in
               ("Shoulder", "Arm", "ForeArm", "Hand", "HandThumb1", "UpLeg", "Leg", "Foot",
                "ToeBase")]
UNREAL = ["root", "pelvis", "spine_01", "spine_02", "spine_03", "neck_01", "head"]
for _s in "lr":
    UNREAL += [f"{b}_{_s}" for b in ("clavicle", "upperarm", "upperarm_twist_01", "lowerarm",
                                    "hand", "thigh", "calf", "calf_twist_01", "foot", "ball")]
METARIG = ["spine", "spine.001", "spine.002", "spine.003", "spine.004", "spine.005", "spine.006",
           "face"]
for _s in "LR":
    METARIG += [f"{b}.{_s}" for b in ("shoulder", "upper_arm", "forearm", "hand", "thigh", "shin",
                                      "foot", "toe", "pelvis", "breast")]
RIGIFY = (["root", "torso", "hips", "chest", "neck", "head", "MCH-torso.parent"]
          + ["DEF-" + n for n in METARIG] + ["ORG-" + n for n in METARIG])
for _s in "LR":
    RIGIFY += [f"{b}.{_s}" for b in ("shoulder", "upper_arm_fk", "forearm_fk", "hand_fk",
                                     "thigh_fk", "shin_fk", "foot_fk", "upper_arm_parent",
                                     "thigh_parent", "hand_ik", "foot_ik")]


def test_split_side_variants():
    assert bm.split_side("mixamorig:LeftUpLeg") == ("l", "upleg")
    assert bm.split_side("RightForeArm") == ("r", "forearm")
    assert bm.split_side("upper_arm.L") == ("l", "upperarm")
    assert bm.split_side("calf_r") == ("r", "calf")
    assert bm.split_side("L_Thigh") == ("l", "thigh")
    assert bm.split_side("R-Shin") == ("r", "shin")
    assert bm.split_side("LHipJoint") == ("l", "hipjoint")
    assert bm.split_side("UpperLeg_L") == ("l", "upperleg")
    assert bm.split_side("Arm Left") == ("l", "arm")
    assert bm.split_side("lowerback") == ("", "lowerback")
    assert bm.split_side("spine.001") == ("", "spine001")


def test_mixamo():
    m = bm.auto_map(MIXAMO)
    assert bm.detect_scheme(MIXAMO) == "names"
    assert m["pelvis"] == "mixamorig:Hips" and m["spine"] == "mixamorig:Spine"
    assert m["neck"] == "mixamorig:Neck" and m["head"] == "mixamorig:Head"
    assert m["clavicle_l"] == "mixamorig:LeftShoulder"
    assert m["upper_arm_l"] == "mixamorig:LeftArm" and m["forearm_r"] == "mixamorig:RightForeArm"
    assert m["thigh_r"] == "mixamorig:RightUpLeg" and m["shin_l"] == "mixamorig:LeftLeg"
    assert m["hip_l"] == "" and m["hip_r"] == ""
    bm.check_mapping(m, MIXAMO)


def test_unreal_mannequin():
    m = bm.auto_map(UNREAL)
    assert (m["pelvis"], m["spine"], m["neck"], m["head"]) == ("pelvis", "spine_01", "neck_01",
                                                                 "head")
    assert (m["clavicle_l"], m["upper_arm_l"], m["forearm_l"]) == ("clavicle_l", "upperarm_l",
                                                                   "lowerarm_l")
    assert (m["thigh_r"], m["shin_r"]) == ("thigh_r", "calf_r")


def test_metarig_and_rigify():
    m = bm.auto_map(METARIG)
    assert bm.detect_scheme(METARIG) == "metarig"
    assert (m["pelvis"], m["spine"], m["neck"], m["head"]) == ("spine", "spine.001", "spine.004",
                                                                 "spine.006")
    assert (m["upper_arm_r"], m["shin_l"], m["clavicle_l"]) == ("upper_arm.R", "shin.L",
                                                                "shoulder.L")
    deform = [n for n in RIGIFY if n.startswith("DEF-")]
    assert bm.detect_scheme(deform) == "metarig-DEF"
    assert bm.auto_map(deform)["thigh_l"] == "DEF-thigh.L"
    r = bm.auto_map(RIGIFY)
    assert bm.detect_scheme(RIGIFY) == "rigify"
    assert (r["pelvis"], r["spine"], r["upper_arm_l"], r["shin_r"]) == (
        "torso", "chest", "upper_arm_fk.L", "shin_fk.R")


def test_bvh_conventions():
    cmu = ["Hips", "LHipJoint", "LeftHip", "LeftKnee", "LeftAnkle", "RHipJoint", "RightHip",
           "RightKnee", "RightAnkle", "lowerback", "Chest", "Chest2", "lowerneck", "Neck", "Head",
           "LeftCollar", "LeftShoulder", "LeftElbow", "LeftWrist", "RightCollar",
           "RightShoulder", "RightElbow", "RightWrist"]
    m = bm.auto_map(cmu)
    assert (m["clavicle_l"], m["upper_arm_l"], m["forearm_l"]) == ("LeftCollar", "LeftShoulder",
                                                                   "LeftElbow")
    assert (m["hip_l"], m["thigh_l"], m["shin_l"]) == ("LHipJoint", "LeftHip", "LeftKnee")
    assert m["spine"] == "lowerback"
    bandai = ["joint_Root", "Hips", "Spine", "Chest", "Neck", "Head", "Shoulder_L", "UpperArm_L",
              "LowerArm_L", "Hand_L", "UpperLeg_L", "LowerLeg_L", "Foot_L", "Toes_L",
              "Shoulder_R", "UpperArm_R", "LowerArm_R", "Hand_R", "UpperLeg_R", "LowerLeg_R",
              "Foot_R", "Toes_R"]
    m = bm.auto_map(bandai)
    assert (m["pelvis"], m["clavicle_r"], m["upper_arm_r"], m["forearm_r"]) == (
        "Hips", "Shoulder_R", "UpperArm_R", "LowerArm_R")
    assert (m["thigh_l"], m["shin_l"]) == ("UpperLeg_L", "LowerLeg_L")
    bm.check_mapping(m, bandai)


def test_check_mapping_errors():
    m = bm.auto_map(MIXAMO)
    with pytest.raises(VidmocapError, match="does not have"):
        bm.check_mapping(dict(m, head="mixamorig:Skull"), MIXAMO)
    with pytest.raises(VidmocapError, match="mapped twice"):
        bm.check_mapping(dict(m, neck="mixamorig:Head"), MIXAMO)
    with pytest.raises(VidmocapError, match="'thigh_l' is not mapped"):
        bm.check_mapping(dict(m, thigh_l=""), MIXAMO)
    with pytest.raises(VidmocapError, match="unknown slot"):
        bm.check_mapping(dict(m, tail="x"), MIXAMO)


def test_preset_round_trip(tmp_path):
    m = dict(bm.auto_map(MIXAMO), head="")
    path = tmp_path / "presets" / "mixamo.json"
    bm.save_preset(str(path), m)
    assert bm.load_preset(str(path)) == m
    assert sorted(json.loads(path.read_text())["mapping"]) == sorted(bm.SLOTS)


@pytest.mark.parametrize("content, message", [
    ("{", "not JSON"),
    ('{"format": "other"}', "not a VidMocap bone-mapping preset"),
    ('{"format": "vidmocap-bone-map", "version": 9, "mapping": {}}', "version 9"),
    ('{"format": "vidmocap-bone-map", "version": 1, "mapping": {"tail": "x"}}', "unknown slot"),
    ('{"format": "vidmocap-bone-map", "version": 1, "mapping": {"head": 3}}', "must name a bone"),
])
def test_bad_presets(tmp_path, content, message):
    path = tmp_path / "bad.json"
    path.write_text(content)
    with pytest.raises(VidmocapError, match=message):
        bm.load_preset(str(path))
    with pytest.raises(VidmocapError, match="no such"):
        bm.load_preset(str(tmp_path / "missing.json"))
