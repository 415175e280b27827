"""A text progress bar on stderr for the command line (core functions take a ``progress`` callback)."""

import sys
import time


class StderrProgress:
    """Callable ``progress(done, total, message="")`` drawing one updating line on stderr."""

    def __init__(self, label, *, stream=None, min_interval_s=0.1):
        self.label = label
        self.stream = stream or sys.stderr
        self.min_interval_s = min_interval_s
        self._last = 0.0
        self._start = time.monotonic()

    def __call__(self, done, total, message=""):
        now = time.monotonic()
        if done < total and now - self._last < self.min_interval_s:
            return
        self._last = now
        frac = done / total if total else 1.0
        width = 30
        bar = "#" * int(frac * width) + "-" * (width - int(frac * width))
        rate = done / max(now - self._start, 1e-9)
        self.stream.write(f"\r{self.label} [{bar}] {done}/{total} {rate:5.1f}/s {message}".rstrip())
        if done >= total:
            self.stream.write("\n")
        self.stream.flush()
