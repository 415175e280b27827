"""Atomic output: every file the core writes appears whole or not at all.

A writer fills a temporary file beside the target and renames it into place (``os.replace`` is
atomic on one file system); on any failure the temporary file is removed and the target is left
as it was. OS errors become a one-line VidmocapError naming the file.
"""

import contextlib
import json
import os
import tempfile

from .errors import VidmocapError


@contextlib.contextmanager
def atomic_output(path, suffix):
    """Yield a temporary path beside ``path`` (its folder created if needed); on a clean exit
    rename it to ``path``; always remove it otherwise."""
    folder = os.path.dirname(os.path.abspath(path))
    try:
        os.makedirs(folder, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=suffix, dir=folder)
        os.close(fd)
    except OSError as err:
        raise VidmocapError(f"{path}: cannot write ({err.strerror})") from None
    try:
        yield tmp
        os.replace(tmp, path)
    except OSError as err:
        raise VidmocapError(f"{path}: cannot write ({err.strerror})") from None
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def write_bytes(path, data):
    """Write ``data`` (bytes) to ``path`` atomically."""
    with atomic_output(path, os.path.splitext(str(path))[1] or ".tmp") as tmp:
        with open(tmp, "wb") as f:
            f.write(data)


def write_text(path, text):
    """Write ``text`` (str, UTF-8) to ``path`` atomically."""
    write_bytes(path, text.encode("utf-8"))


def write_json(path, data, *, indent=None):
    """Write ``data`` as JSON to ``path`` atomically (compact unless ``indent`` is given)."""
    separators = (",", ":") if indent is None else None
    write_text(path, json.dumps(data, indent=indent, separators=separators))
