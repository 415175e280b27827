"""The one exception type the core raises for bad input or impossible work.

Callers (the command line, Blender operators) turn it into a one-line message; the message
always names what is wrong (file, joint, frame) and never needs a traceback to be understood.
"""


class VidmocapError(Exception):
    """Bad input or a problem the user can act on; ``str(err)`` is the one-line message."""
