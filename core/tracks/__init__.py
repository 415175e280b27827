"""Stage 1, clip -> tracks: the 16 joints followed through a clip from the artist's markers.

In:  a clip (``core.io.video.VideoSource``), the 16 markers on the first frame
     (``core.io.formats.Markers``), optional keyframes {frame: {joint: (x, y)}}.
Out: ``core.io.formats.Tracks``: per frame the 16 joints in pixels (F, 16, 2) float64, their
     confidence (F, 16) in [0, 1], and with the landmark model the model's pose presence and its
     3D of our joints (the 3D stage's depth cue).

``tracker.make_run`` / ``tracker.track_clip`` choose the tracker: with the landmark model on, the
fused tracker (``fusion``, the learned cue of ``landmarks`` held together by the paper's Kalman
filter and morph-blocks, its tracks smoothed over the clip by ``smoothing``); off, the paper's
tracker alone (``tracker.TrackingRun``, section 3):
``kalman`` (eqs 1-2), ``morph_block`` and ``search_path`` (eqs 3-5, figure 4), ``plan`` (top to
bottom), and the additions beside them (``flow``, ``colour``, ``image``, ``loss``, ``trunk_rise``,
``limb_fold``, ``borrow``, ``geometry``, ``sibling_search``). docs/tracker.md describes them.
"""
