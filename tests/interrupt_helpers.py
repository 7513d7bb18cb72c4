"""Children that get Ctrl-C: the shared harness of tests/test_interrupt.py and tests/test_interrupt_scipy.py.

A child runs ``prelude + body`` (with this checkout's ``src`` first on its path), prints ``ready`` between the
two, and gets SIGINT a moment later; a stray KeyboardInterrupt never reaches the test session.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

SRC = str(Path(__file__).resolve().parents[1] / "src")


def child_env() -> dict:
    """The environment of a child: this checkout's ``src`` first on ``PYTHONPATH``."""
    return dict(os.environ, PYTHONPATH=SRC + os.pathsep + os.environ.get("PYTHONPATH", ""))


def signal_child(prelude: str, body: str, delay: float, signals: int = 1, timeout: float = 240.0):
    """Run ``prelude`` + ``print('ready')`` + ``body`` in a child; ``signals`` SIGINTs (0.2 s apart), the first
    ``delay`` s after ``ready``.

    Returns the child's last JSON line (``None`` if it printed none), the seconds from the first signal to
    its exit, its return code and its stderr.
    """
    code = prelude + "print('ready', flush=True)\n" + textwrap.dedent(body)
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=child_env())
    try:
        t_start = time.monotonic()
        line = proc.stdout.readline()
        while line and line.strip() != "ready":
            assert time.monotonic() - t_start < timeout, "the child did not get ready"
            line = proc.stdout.readline()
        assert line.strip() == "ready", proc.stderr.read()
        time.sleep(delay)
        t_sig = time.monotonic()
        for k in range(signals):
            if k:
                time.sleep(0.2)
            proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
        took = time.monotonic() - t_sig
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    lines = [ln for ln in out.splitlines() if ln.startswith("{")]
    return (json.loads(lines[-1]) if lines else None), took, proc.returncode, err
