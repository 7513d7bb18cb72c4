"""Ctrl-C deferred to the next safe point of a run in Python (the scipy engine; docs/engines.md, "Interrupting a run").

A ``KeyboardInterrupt`` raised wherever the interpreter happens to be (inside a solver's step, between two
updates of the switch log) would leave a run's state half written.  :func:`deferred` replaces Python's
default SIGINT handler for the duration of a run on the main thread by one that only notes the signal; the
run looks at the note after each accepted step and ends there, with its partial result.  A second Ctrl-C
raises ``KeyboardInterrupt`` at once (a user function that never returns is stopped that way).  Another
thread, or a SIGINT handler of the user's own, is left alone: nothing is deferred then.
"""

from __future__ import annotations

import signal
import threading
from contextlib import contextmanager


@contextmanager
def deferred():
    """While the block runs: the first Ctrl-C appends ``True`` to the yielded list, the second raises
    ``KeyboardInterrupt``.  Python's default handler is back at the end of the block, however it ends (unless
    code inside the block installed a handler of its own: that one stays)."""
    pending: list[bool] = []
    if threading.current_thread() is not threading.main_thread() or \
            signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        yield pending
        return

    def handler(signum, frame):
        if pending:
            raise KeyboardInterrupt
        pending.append(True)

    signal.signal(signal.SIGINT, handler)
    try:
        yield pending
    finally:
        if signal.getsignal(signal.SIGINT) is handler:  # (a handler set meanwhile, by a user function, stays)
            signal.signal(signal.SIGINT, signal.default_int_handler)
