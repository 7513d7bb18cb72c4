"""Benchmarks of the engines on the Lorenz case study (see ``supervisory.app.bench``).

Usage: ``python benchmarks/lorenz.py [--out bench_lorenz.json] [--batch-size 1000]``
(the same as ``supervisory bench``).
"""

from supervisory.app.bench import main

if __name__ == "__main__":
    raise SystemExit(main())
