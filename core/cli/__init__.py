"""``python -m core COMMAND``: the core's command line (``main``), one module per command group.

``main`` (track, and the parser), ``solve`` (solve, run), ``demo`` (the built-in sample),
``batch`` (a folder of clips), ``model`` (the landmark model file); ``common`` holds the checks
every command makes before any work (bad input: one line, exit 2, no output).
"""
