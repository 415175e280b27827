"""Stage 2, tracks -> skeleton: the 3D joints of every frame from the 2D tracks (paper section 4).

In:  ``core.io.formats.Tracks`` (pixels, confidence, optionally the landmark model's 3D), the
     camera's focal length if known (pixels) and the person's height (metres).
Out: ``core.io.formats.Skeleton3D``: per frame the 16 joints in camera space (F, 16, 3) float64,
     metres, with the solved camera; ``world_frame`` turns it Z up with the floor at Z = 0.

``reconstruct.reconstruct`` runs the solve: ``bone_lengths`` (the clip's own proportions),
``key_triangle`` and ``calibrate`` (the shoulders-chest triangle, eqs 6-11), ``camera`` (the
pin-hole model), ``depth_choice`` (centre to fringe, the near/far choice over the whole clip,
with ``model_depth`` the learned depth-order cue), ``torso_pose`` and ``torso_repair``, then
``refine`` (one robust least-squares over the clip). ``focal_estimate`` and ``upright_focal``
find the focal when it is not given. docs/reconstruction.md describes them.
"""
