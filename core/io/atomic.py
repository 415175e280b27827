"""Atomic output: every file the core writes appears whole or not at all.

A writer fills a temporary file beside the target and renames it into place (``os.replace`` is
atomic on one file system); on any failure the temporary file is removed and the target is left
as it was. The file gets the mode any tool's new file gets, 0666 less the user's umask (the
temporary file starts 0600). OS errors become a one-line VidmocapError naming the file.
"""

import contextlib
import json
import os
import tempfile

from ..errors import VidmocapError


def new_file_mode():
    """The mode of a newly created file: 0o666 without the bits of the process's umask."""
    return 0o666 & ~_umask()


def _umask():
    """The process's umask: from Linux's /proc (read only), else by setting it and setting it
    back (os.umask both sets and returns it; another thread could create a file in between)."""
    try:
        with open("/proc/self/status", encoding="ascii") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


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
        os.chmod(tmp, new_file_mode())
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
