"""Which bone of a target armature each part of the VidMocap skeleton drives, found automatically.

A mapping is ``{slot: target bone name}``. The slots are the 15 VidMocap bones
(``core.body.BONES``) plus ``"pelvis"``: the body's root frame (hip line and spine), which
drives the target's hip bone and carries the root motion. A slot mapped to ``""`` drives nothing.

Recognised naming schemes, tried in this order:
- a generated Rigify rig: its FK controls (``torso``, ``chest``, ``upper_arm_fk.L``, ...), the
  bones an animator keys (the ``DEF-``/``ORG-`` bones follow them through constraints);
- Blender's human metarig and a Rigify deform-only skeleton (``spine``, ``spine.001``..,
  ``upper_arm.L``; the same with ``DEF-`` or ``ORG-`` in front);
- everything else by name: Mixamo (``mixamorig:LeftUpLeg``), the Unreal mannequin (``pelvis``,
  ``spine_01``, ``upperarm_l``, ``lowerarm_l``, ``calf_l``), BVH conventions (``LeftHip``,
  ``LeftCollar``, ``UpperLeg_L``), with the side written as Left/Right, .L/.R, _l/_r, L_/R_.
"""

import re

from ..io.atomic import write_json
from ..errors import VidmocapError
from ..io.formats import load_json
from ..body import BONES

SLOTS = ("pelvis",) + tuple(name for name, _head, _tail in BONES)
PRESET_FORMAT = "vidmocap-bone-map"
PRESET_VERSION = 1

_SIDE_OF_SLOT = {slot: slot[-1] if slot[-2:] in ("_l", "_r") else "" for slot in SLOTS}

# Generated Rigify rig: the FK controls. "torso" moves and turns the whole body.
_RIGIFY_CONTROLS = {
    "pelvis": "torso", "spine": "chest", "neck": "neck", "head": "head",
    "clavicle_l": "shoulder.L", "upper_arm_l": "upper_arm_fk.L", "forearm_l": "forearm_fk.L",
    "clavicle_r": "shoulder.R", "upper_arm_r": "upper_arm_fk.R", "forearm_r": "forearm_fk.R",
    "thigh_l": "thigh_fk.L", "shin_l": "shin_fk.L",
    "thigh_r": "thigh_fk.R", "shin_r": "shin_fk.R",
}
# Blender's human metarig ("spine" is its pelvis bone; spine.004-.005 the neck, .006 the head).
_METARIG = {
    "pelvis": "spine", "spine": "spine.001", "neck": "spine.004", "head": "spine.006",
    "clavicle_l": "shoulder.L", "upper_arm_l": "upper_arm.L", "forearm_l": "forearm.L",
    "clavicle_r": "shoulder.R", "upper_arm_r": "upper_arm.R", "forearm_r": "forearm.R",
    "thigh_l": "thigh.L", "shin_l": "shin.L",
    "thigh_r": "thigh.R", "shin_r": "shin.R",
}
# The switches a generated Rigify rig needs so that its FK controls drive the limbs:
# {bone: property}, value 1.0 = FK.
RIGIFY_FK_SWITCHES = {"upper_arm_parent.L": "IK_FK", "upper_arm_parent.R": "IK_FK",
                      "thigh_parent.L": "IK_FK", "thigh_parent.R": "IK_FK"}

# Other schemes by name: per slot, base names (lower case, no separators, side removed) in order
# of preference. Each target bone is used once, so a name two slots accept (BVH's "shoulder" is
# the upper arm when a "collar" exists, the clavicle otherwise) goes to the first that finds it.
_ALIASES = {
    "pelvis": ("hips", "pelvis", "hip"),
    "spine": ("spine", "spine01", "spine1", "lowerback", "abdomen", "spinelower"),
    "neck": ("neck", "neck01", "neck1", "lowerneck"),
    "head": ("head",),
    "clavicle": ("clavicle", "collar", "shoulder"),
    "upper_arm": ("upperarm", "uparm", "arm", "shoulder"),
    "forearm": ("forearm", "lowerarm", "lowarm", "elbow"),
    "hip": ("hipjoint",),
    "thigh": ("thigh", "upperleg", "upleg", "hip"),
    "shin": ("shin", "calf", "lowerleg", "leg", "knee"),
}

_NAMESPACE = re.compile(r"^.*[:|]")        # mixamorig:, mixamorig1:, Armature|
_SEPARATORS = re.compile(r"[\s._\-]+")
_SIDE_PATTERNS = (                          # (regex on the name without namespace, side)
    (re.compile(r"^left", re.I), "l"), (re.compile(r"^right", re.I), "r"),
    (re.compile(r"left$", re.I), "l"), (re.compile(r"right$", re.I), "r"),
    (re.compile(r"[._\-\s]l$", re.I), "l"), (re.compile(r"[._\-\s]r$", re.I), "r"),
    (re.compile(r"^l[._\-\s]", re.I), "l"), (re.compile(r"^r[._\-\s]", re.I), "r"),
    (re.compile(r"^L(?=[A-Z])"), "l"), (re.compile(r"^R(?=[A-Z])"), "r"),
    (re.compile(r"[._\-\s]l(?=[._\-\s]?\d+$)", re.I), "l"),
    (re.compile(r"[._\-\s]r(?=[._\-\s]?\d+$)", re.I), "r"),
)


def split_side(name):
    """(side, base) of a bone name: side "l", "r" or ""; base lower case without separators.

    >>> split_side("mixamorig:LeftUpLeg"), split_side("calf_l"), split_side("spine.001")
    (('l', 'upleg'), ('l', 'calf'), ('', 'spine001'))
    """
    bare = _NAMESPACE.sub("", name)
    for pattern, side in _SIDE_PATTERNS:
        match = pattern.search(bare)
        if match:
            bare = bare[:match.start()] + " " + bare[match.end():]
            return side, _SEPARATORS.sub("", bare).lower()
    return "", _SEPARATORS.sub("", bare).lower()


def _slot_kind(slot):
    side = _SIDE_OF_SLOT[slot]
    return (slot[:-2], side) if side else (slot, "")


def _table_mapping(table, names, prefix=""):
    present = set(names)
    return {slot: (prefix + bone if prefix + bone in present else "")
            for slot, bone in table.items()}


def _alias_mapping(names):
    index = {}
    for name in names:
        index.setdefault(split_side(name), name)
    used = set()
    mapping = {}
    for slot in SLOTS:
        kind, side = _slot_kind(slot)
        mapping[slot] = ""
        for alias in _ALIASES.get(kind, ()):
            bone = index.get((side, alias))
            if bone is not None and bone not in used:
                mapping[slot] = bone
                used.add(bone)
                break
    return mapping


def detect_scheme(names):
    """The naming scheme of a set of bone names: "rigify", "metarig", "metarig-DEF",
    "metarig-ORG" or "names" (anything else, matched by name)."""
    present = set(names)
    if {"torso", "upper_arm_fk.L", "thigh_fk.L"} <= present:
        return "rigify"
    for prefix in ("", "DEF-", "ORG-"):
        if {prefix + "spine.001", prefix + "upper_arm.L", prefix + "thigh.L"} <= present:
            return "metarig" if not prefix else "metarig-" + prefix[:-1]
    return "names"


def auto_map(names):
    """Guess the mapping for an armature with bones ``names`` (any iterable of str).

    Returns {slot: bone name or ""} with every slot of ``SLOTS``.
    """
    names = list(names)
    scheme = detect_scheme(names)
    if scheme == "rigify":
        found = _table_mapping(_RIGIFY_CONTROLS, names)
    elif scheme.startswith("metarig"):
        prefix = scheme[len("metarig-"):] + "-" if "-" in scheme else ""
        found = _table_mapping(_METARIG, names, prefix)
    else:
        found = _alias_mapping(names)
    return {slot: found.get(slot, "") for slot in SLOTS}


def check_mapping(mapping, names, *, where="bone mapping"):
    """Raise VidmocapError unless ``mapping`` only uses known slots and existing target bones,
    maps no bone twice, and maps the slots a retarget cannot do without (pelvis, thighs, shins).
    """
    present = set(names)
    seen = {}
    for slot, bone in mapping.items():
        if slot not in SLOTS:
            raise VidmocapError(f"{where}: unknown slot {slot!r} (slots are: {', '.join(SLOTS)})")
        if not bone:
            continue
        if bone not in present:
            raise VidmocapError(f"{where}: slot {slot!r} names bone {bone!r}, which the target "
                                f"armature does not have")
        if bone in seen:
            raise VidmocapError(f"{where}: bone {bone!r} is mapped twice ({seen[bone]!r} and "
                                f"{slot!r})")
        seen[bone] = slot
    for slot in ("pelvis", "thigh_l", "shin_l", "thigh_r", "shin_r"):
        if not mapping.get(slot):
            raise VidmocapError(f"{where}: slot {slot!r} is not mapped to a target bone")


def save_preset(path, mapping):
    """Write a mapping as a JSON preset (atomically)."""
    unknown = [slot for slot in mapping if slot not in SLOTS]
    if unknown:
        raise VidmocapError(f"{path}: unknown slot {unknown[0]!r}")
    data = {"format": PRESET_FORMAT, "version": PRESET_VERSION,
            "mapping": {slot: str(mapping.get(slot, "")) for slot in SLOTS}}
    write_json(path, data, indent=1)


def load_preset(path):
    """Read a JSON preset written by ``save_preset``: {slot: bone name or ""} for every slot."""
    data = load_json(path, "bone-mapping preset")
    if not isinstance(data, dict) or data.get("format") != PRESET_FORMAT:
        raise VidmocapError(f"{path}: not a VidMocap bone-mapping preset")
    version = data.get("version")
    if isinstance(version, bool) or not isinstance(version, int) or version != PRESET_VERSION:
        raise VidmocapError(f"{path}: preset version {version!r} is not supported")
    mapping = data.get("mapping")
    if not isinstance(mapping, dict):
        raise VidmocapError(f"{path}: 'mapping' must map slots to bone names")
    out = {slot: "" for slot in SLOTS}
    for slot, bone in mapping.items():
        if slot not in SLOTS:
            raise VidmocapError(f"{path}: unknown slot {slot!r}")
        if not isinstance(bone, str):
            raise VidmocapError(f"{path}: slot {slot!r} must name a bone (a string)")
        out[slot] = bone
    return out
