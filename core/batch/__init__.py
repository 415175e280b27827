"""A folder of clips -> one output folder per clip, as independent, idempotent tasks.

In:  a folder of clips, each with its markers (``tasks.find_clips``), and the options of ``run``.
Out: per clip its tracks, skeleton and the asked-for Blender outputs, each written whole, with a
     manifest that lets a rerun skip finished clips (``tasks``); ``engine`` runs the tasks here
     one after another or as Dask tasks on a cluster (the only module that imports Dask).
"""
