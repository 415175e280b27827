"""Input and output: what the stages read and write, kept apart from what they compute.

In:  a movie file or an image sequence (``video.open_video`` -> ``VideoSource``, frames streamed
     one at a time as BGR uint8 (H, W, 3)); the project's JSON files (``formats``: markers,
     keyframes, tracks, skeleton, camera).
Out: the same JSON files, written whole or not at all (``atomic``); pictures of 2D tracks
     (``overlay``: a movie or a contact sheet) and of results (``preview_sheet``).

The formats are those of the benchmark (../shared/bench/README.md), documented in ``formats``.
"""
