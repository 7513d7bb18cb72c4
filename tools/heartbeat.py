"""Run a command and say that it is still working when it has been silent for a while (``make install``/``demo``).

``python tools/heartbeat.py LABEL -- CMD ...`` runs ``CMD``, passes its output through line by
line, and prints ``   ... still LABEL (N s)`` whenever it has printed nothing for
``HEARTBEAT_S`` seconds (default 3), so a long quiet step (``pip install`` of numba and scipy
on a fresh clone) shows it is alive (issue 18: a stage line at least every 5 s).  Exits with the
command's exit code.  Standard library only.
"""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time


def main(argv: list[str]) -> int:
    if "--" not in argv or argv.index("--") == 0 or argv.index("--") == len(argv) - 1:
        print("usage: heartbeat.py LABEL -- CMD [ARGS...]", file=sys.stderr)
        return 2
    k = argv.index("--")
    label, cmd = " ".join(argv[:k]), argv[k + 1:]
    every = float(os.environ.get("HEARTBEAT_S", "3"))
    t0 = time.monotonic()
    last = [t0]
    done = threading.Event()

    def beat():
        while not done.wait(0.5):
            now = time.monotonic()
            if now - last[0] >= every:
                print(f"   ... still {label} ({now - t0:.0f} s)", flush=True)
                last[0] = now

    th = threading.Thread(target=beat, daemon=True)
    th.start()
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, bufsize=0)
    buf = b""
    while True:
        chunk = p.stdout.read1(65536) if hasattr(p.stdout, "read1") else p.stdout.read(1)
        if not chunk:
            break
        buf += chunk
        *lines, buf = buf.split(b"\n")
        for line in lines:
            sys.stdout.buffer.write(line + b"\n")
            last[0] = time.monotonic()
        sys.stdout.flush()
    if buf:
        sys.stdout.buffer.write(buf + b"\n")
    rc = p.wait()
    done.set()
    th.join()
    print(f"   done: {label} ({time.monotonic() - t0:.0f} s)", flush=True)
    return rc


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
