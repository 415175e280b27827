"""Holding back what Blender's C code prints around the few bpy calls that chatter.

Saving a .blend prints ``Saved copy as ".tmp-123-result.blend"`` (our temporary name), every
still render prints ``Saved: '/tmp/vidmocap-preview-.../000001.png'``, the first offscreen render
of a headless Blender prints ``EGL Error (0x3009): EGL_BAD_MATCH`` three times while it looks for
a GPU context (and then renders fine), the FBX exporter prints its own progress, and loading an
unreadable movie prints ``IMB_load_image_from_file_descriptor: couldn't get mapping``. None of it
is for the user: ``held_output()`` points file descriptors 1 and 2 at a temporary file around
such a call and prints what was held only when the call raises.
"""

import contextlib
import ctypes
import os
import sys
import tempfile


def _c_flush():
    """Flush the C library's stdio buffers (what Blender printed but has not written yet)."""
    try:
        libc = ctypes.CDLL(None)  # POSIX: the process's own C library
        libc.fflush(None)
    except (OSError, AttributeError, TypeError):  # e.g. Windows: no CDLL(None); nothing to flush
        pass


@contextlib.contextmanager
def held_output():
    """Run the block with C-level stdout and stderr going to a temporary file; if the block
    raises, what it printed goes to stderr before the exception propagates, else it is dropped.

    Python's own sys.stdout / sys.stderr are flushed first and keep working (into the held
    file while the block runs when they write to descriptors 1 and 2)."""
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    _c_flush()
    try:
        saved = (os.dup(1), os.dup(2))
    except OSError:  # no descriptors 1 and 2 (a GUI Blender on Windows): nothing to hold
        yield
        return
    held = tempfile.TemporaryFile()
    try:
        os.dup2(held.fileno(), 1)
        os.dup2(held.fileno(), 2)
        try:
            yield
        except BaseException:
            _restore(saved)
            held.seek(0)
            data = held.read()
            while data:
                data = data[os.write(2, data):]
            raise
        _restore(saved)
    finally:
        for fd in saved:
            os.close(fd)
        held.close()


def _restore(saved):
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    _c_flush()
    os.dup2(saved[0], 1)
    os.dup2(saved[1], 2)
