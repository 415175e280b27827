"""The one place that knows how Blender's animation API differs between 4.2 and 5.x.

- 4.2 and 4.3: an Action holds its F-curves directly (``action.fcurves``).
- 4.4 to 4.5: "slotted" (layered) Actions: F-curves live in a channelbag of a keyframe strip on a
  layer, one channelbag per slot; an ID animates through ``anim_data.action`` plus
  ``anim_data.action_slot``. ``action.fcurves`` still works there for the first slot (deprecated).
- 5.0 and later: the legacy ``action.fcurves`` is gone; only the slotted path exists.

Everything else in the add-on keys through these functions, so no other module tests versions.
Keys are written in bulk: ``keyframe_points.add(n)`` then ``foreach_set("co", ...)``, which is
orders of magnitude faster than ``keyframe_insert`` per frame.
"""

import bpy
import numpy as np

SLOTTED = hasattr(bpy.types, "ActionSlot")  # 4.4+


def assign_action(owner, name):
    """Return the Action ``name`` assigned to ``owner`` (an ID), created if needed, emptied of keys.

    Re-running never stacks: the same Action is reused, its old F-curves removed, and (4.4+) the
    same slot is reused for ``owner``.
    """
    action = bpy.data.actions.get(name)
    if action is None:
        action = bpy.data.actions.new(name)
    anim = owner.animation_data or owner.animation_data_create()
    anim.action = action
    if SLOTTED:
        slot = anim.action_slot
        if slot is None:
            slot = next((s for s in action.slots if s.target_id_type == owner.id_type), None)
            if slot is None:
                slot = action.slots.new(id_type=owner.id_type, name=owner.name)
            anim.action_slot = slot
    clear_fcurves(action)
    return action


def _channelbag(action, slot, *, create):
    """The channelbag of ``slot`` on the first keyframe strip of ``action`` (4.4+)."""
    if not action.layers:
        if not create:
            return None
        action.layers.new("Layer").strips.new(type='KEYFRAME')
    layer = action.layers[0]
    if not layer.strips:
        if not create:
            return None
        layer.strips.new(type='KEYFRAME')
    return layer.strips[0].channelbag(slot, ensure=create)


def fcurves(action):
    """All F-curves of ``action`` (every slot): a list."""
    if not SLOTTED:
        return list(action.fcurves)
    out = []
    for layer in action.layers:
        for strip in layer.strips:
            for bag in getattr(strip, "channelbags", ()):
                out.extend(bag.fcurves)
    return out


def clear_fcurves(action):
    """Remove every F-curve of ``action``."""
    if not SLOTTED:
        action.fcurves.clear()
        return
    for layer in action.layers:
        for strip in layer.strips:
            for bag in getattr(strip, "channelbags", ()):
                bag.fcurves.clear()


def new_fcurve(owner, action, data_path, index, group):
    """A new F-curve on ``action`` for ``owner``'s slot, in the channel group ``group``."""
    if not SLOTTED:
        return action.fcurves.new(data_path, index=index, action_group=group)
    bag = _channelbag(action, owner.animation_data.action_slot, create=True)
    return bag.fcurves.new(data_path, index=index, group_name=group)


def key_array(owner, action, data_path, frames, values, group):
    """Key ``values`` (F, C) float on ``frames`` (F,) for each of the C array indices of data_path.

    One F-curve per column, all keys added in one bulk call, linear interpolation (one key per
    frame, so curves through them need no easing).
    """
    frames = np.asarray(frames, dtype=np.float32)
    values = np.asarray(values, dtype=np.float32)
    linear = bpy.types.Keyframe.bl_rna.properties["interpolation"].enum_items["LINEAR"].value
    for index in range(values.shape[1]):
        curve = new_fcurve(owner, action, data_path, index, group)
        points = curve.keyframe_points
        points.add(len(frames))
        co = np.column_stack([frames, values[:, index]]).ravel()
        points.foreach_set("co", co)
        points.foreach_set("interpolation", np.full(len(frames), linear, dtype=np.int32))
        curve.update()
