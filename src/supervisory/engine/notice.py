"""A one-line notice while something slow happens for the first time (numba compiling the engine).

The first numba run on a machine compiles the engine's kernel (about a minute or two on two cores;
cached on disk afterwards) and each new system's functions (a second or so).  Silence through that
looks like a hang, so :func:`compiling` logs one line on the ``supervisory`` logger when the work
takes longer than a second, and one more with the time it took.  Without any logging set-up the
lines go to stderr (Python's last-resort handler shows warnings); the CLI shows them as they come.
"""

from __future__ import annotations

import logging
import signal
import threading
import time
from contextlib import contextmanager

LOG = logging.getLogger("supervisory")


@contextmanager
def compiling(what: str, expected: str, after: float = 1.0):
    """Log ``compiling <what> (<expected>) ...`` if the block runs longer than ``after`` seconds.

    Ctrl-C during the block always ends it with ``KeyboardInterrupt``: numba runs Python code inside
    ctypes callbacks while it compiles, and a ``KeyboardInterrupt`` raised there is printed and dropped
    ("Exception ignored on calling ctypes callback function"), the compile going on.  So the block
    remembers a Ctrl-C (:func:`_remembering_sigint`) and raises it at its end if nothing else did.
    """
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
    ok = False
    try:
        with _remembering_sigint() as seen:
            yield
            if seen:  # a Ctrl-C that a ctypes callback dropped
                raise KeyboardInterrupt
        ok = True
    finally:
        done.set()
        timer.cancel()
        if said:
            dt = time.perf_counter() - t0
            if ok:
                LOG.warning("supervisory: compiled %s in %.1f s", what, dt)
            else:
                LOG.warning("supervisory: compiling %s stopped after %.1f s", what, dt)


@contextmanager
def _remembering_sigint():
    """While the block runs (main thread, default Ctrl-C handling only): a SIGINT handler that records the
    signal in the yielded list and raises ``KeyboardInterrupt`` as the default one does."""
    seen: list[bool] = []
    if threading.current_thread() is not threading.main_thread() or \
            signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        yield seen  # (another thread, or a handler of the user's: left alone)
        return

    def handler(signum, frame):
        seen.append(True)
        raise KeyboardInterrupt

    signal.signal(signal.SIGINT, handler)
    try:
        yield seen
    finally:
        signal.signal(signal.SIGINT, signal.default_int_handler)
