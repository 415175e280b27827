"""After the solve, skeleton -> any armature: the maths of retargeting, kept apart from Blender.

In:  ``core.io.formats.Skeleton3D`` (world frame, metres) and a target armature described as
     rest-pose bone heads, tails and rolls (numpy arrays), or a mapping preset (JSON).
Out: per-frame bone rotations relative to the rest pose (quaternions (F, B, 4) float64, w first)
     and root translations (``maths``); which target bone each of our parts drives
     (``bone_mapping``); feet pinned while planted (``foot_contact``); a BVH file (``bvh``).

vidmocap_addon keys the results on Blender armatures; docs/retarget.md describes them.
"""
