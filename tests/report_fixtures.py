"""Short scenarios for the report tests (issue 18): a pendulum run and a small Lorenz sweep."""

from __future__ import annotations

from pathlib import Path

from supervisory.app.cli import main

PENDULUM = """# A short pendulum run for the report tests: dwell-time supervisor <T_min> & "quotes"
name = "Short pendulum <run> & co"

[system]
case = "pendulum"
disturbed = true

[supervisor]
kind = "dwell"
entry_ratio = 0.9
dwell = 0.01

[run]
x0 = [0.5, 0.0, -5.0, -1.5]
t_span = [0.0, 4.0]
engine = "scipy"

[run.options]
rtol = 1e-8
atol = 1e-10
"""

SWEEP = """# A small Lorenz sweep for the report tests
name = "Small Lorenz sweep"

[system]
case = "lorenz"
disturbed = true

[supervisor]
kind = "hysteresis"

[run]
t_span = [0.0, 3.0]
engine = "numba"

[run.options]
rtol = 1e-9
atol = 1e-12

[sweep]
runs = 24
low = [0.1, 0.0, 0.0, -15.0, -15.0, -15.0]
high = [0.1, 0.0, 0.0, 15.0, 15.0, 15.0]
seed = 3
entry_ratios = [0.95, 0.99]
chunk = 8
"""

#: the sections each report must have (ids), with what each holds at least: (tables, figures)
EXPECTED = {
    "pendulum": {"run": (0, 0), "tables": (1, 0), "switching": (0, 1), "analysis": (5, 0)},
    "sweep": {"run": (0, 0), "tables": (1, 0), "histograms": (0, 3)},
}


def write_reports(root: Path) -> dict[str, tuple[Path, Path]]:
    """Write both scenarios and their reports under ``root``: name -> (scenario, report)."""
    out = {}
    for name, text, extra in (("pendulum", PENDULUM, ["--quick"]), ("sweep", SWEEP, ["--no-analysis"])):
        scn = root / f"{name}.toml"
        scn.write_text(text, encoding="utf-8")
        rep = root / f"{name}.html"
        code = main(["report", str(scn), "--out", str(rep), *extra])
        assert code == 0 and rep.is_file(), (name, code)
        out[name] = (scn, rep)
    return out
