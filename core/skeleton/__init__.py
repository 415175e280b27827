"""Stage 2, tracks -> skeleton: the 3D joints of every frame from the 2D tracks (paper section 4).

In:  ``core.io.formats.Tracks`` (pixels, confidence, optionally the landmark model's 3D), the
     camera's focal length if known (pixels) and the person's height (metres).
Out: ``core.io.formats.Skeleton3D``: per frame the 16 joints in camera space (F, 16, 3) float64,
     metres, with the solved camera; ``world_frame`` turns it Z up with the floor at Z = 0.

``solve.solve`` runs the solve in order: ``torso_repair``, the focal (given, or found by
``focal_estimate`` and ``upright_focal``), ``bone_lengths`` (the clip's own proportions),
``reconstruct`` (the key triangle by ``calibrate`` and ``key_triangle``, eqs 6-11, with
``torso_pose``; then centre to fringe, the near/far choice over the whole clip in
``depth_choice`` with ``model_depth`` the learned depth-order cue), ``refine`` (one robust
least-squares over the clip) and ``world_frame``. ``camera`` is the pin-hole model.
docs/reconstruction.md describes them.
"""
