"""A one-line notice while something slow happens for the first time (numba compiling the engine).

The first numba run on a machine compiles the engine's kernel (about a minute or two on two cores;
cached on disk afterwards) and each new system's functions (a second or so).  Silence through that
looks like a hang, so :func:`compiling` logs one line on the ``supervisory`` logger when the work
takes longer than a second, and one more with the time it took.  Without any logging set-up the
lines go to stderr (Python's last-resort handler shows warnings); the CLI shows them as they come.
"""

from __future__ import annotations

import logging
import threading
import time
from contextlib import contextmanager

LOG = logging.getLogger("supervisory")


@contextmanager
def compiling(what: str, expected: str, after: float = 1.0):
    """Log ``compiling <what> (<expected>) ...`` if the block runs longer than ``after`` seconds."""
    done = threading.Event()
    said = []
    t0 = time.perf_counter()

    def note():
        if not done.is_set():
            said.append(True)
            LOG.warning("supervisory: compiling %s (%s; cached on disk afterwards) ...", what, expected)

    timer = threading.Timer(after, note)
    timer.daemon = True
    timer.start()
    try:
        yield
    finally:
        done.set()
        timer.cancel()
        if said:
            LOG.warning("supervisory: compiled %s in %.1f s", what, time.perf_counter() - t0)
