"""The paper's Tables 1–2 (Lorenz synchronization, Section 5.2): values and convergence.

* every cell of the cancellation, linear and supervisory rows within 10 % of the
  paper (a printed 0 is matched by a value that prints as 0.000);
* the no-control rows are chaotic: only their magnitude is checked (factor 3);
* the supervisory rows are ill-conditioned: moving the initial state by a few
  ulps moves Table 1's ``J_a`` by more than 1e-2 (checked below), so no
  tolerance converges the value of one run; their cells report the median over
  a perturbation ensemble (``reproduce.ENSEMBLE_SIZE`` runs from x0 and
  ``x0 + 1e-15·max|x0|·ξ``), which is well defined;
* convergence: rerunning at 100× tighter tolerances (on the scipy engine
  ``rtol`` is clamped at ``100 eps`` ≈ 2.2e-14, as scipy does) changes no
  cancellation/linear cell by more than 1e-3 relative and no supervisory cell
  (ensemble median) by more than 1e-2;
* engines: the cancellation/linear cells of the two engines agree to 1e-6; a
  supervisory cell whose ensemble spread is below 1e-7 agrees to 1e-6 as well,
  and every other supervisory nominal value of one engine lies within the
  other's ensemble range (widened by its width): the engines differ in the last
  bits of their steps exactly like a perturbation of x0 does.

Both engines are checked (numba when it is installed).

The paper's values are read from ``<repo>/../shared/reference/paper_tables.json``
(the CI layout), falling back to the packaged copy.
"""

from __future__ import annotations

import functools
import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

from supervisory.cases import lorenz as L
from supervisory.paper.reproduce import ENSEMBLE_SIZE, reproduce_lorenz
from supervisory.scale.sensitivity import perturbation_ensemble

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared" / "reference" / "paper_tables.json"
PACKAGED = REPO / "src" / "supervisory" / "data" / "paper_tables.json"
PAPER = json.loads((SHARED if SHARED.exists() else PACKAGED).read_text(encoding="utf-8"))

TABLES = ("table1_no_disturbance", "table2_disturbance_eq9")
FIXED = ("cancellation", "linear")
CONTROLLERS = FIXED + ("supervisory",)
FUNCTIONALS = ("J_e", "J_a", "J_u")
ICS = ("ic7", "ic8")
EPS = np.finfo(float).eps
ENGINES = ["scipy"] + (["numba"] if importlib.util.find_spec("numba") else [])


def tight_tolerances(engine: str) -> tuple[float, float]:
    """100× the case study's tolerances; scipy clamps rtol at 100 eps."""
    rt = L.RTOL / 100
    return (max(rt, 100 * EPS) if engine == "scipy" else rt), L.ATOL / 100


CELLS = [(t, c, f, i) for t in TABLES for c in CONTROLLERS for f in FUNCTIONALS for i in range(2)]


def _id(cell):
    t, c, f, i = cell
    return f"{t.split('_')[0]}-{c}-{f}-{ICS[i]}"


@pytest.fixture(scope="module", params=ENGINES)
def table_engine(request) -> str:
    return request.param


@functools.lru_cache(maxsize=None)
def _reproduction(engine: str, tight: bool):
    if tight:
        rt, at = tight_tolerances(engine)
        return reproduce_lorenz(controllers=CONTROLLERS, n_samples=2, rtol=rt, atol=at, engine=engine)
    return reproduce_lorenz(controllers=CONTROLLERS, n_samples=2, engine=engine)


@pytest.fixture(scope="module")
def base(table_engine):
    """The non-chaotic rows at the case study's default tolerances (12 runs + the ensembles)."""
    return _reproduction(table_engine, False)


@pytest.fixture(scope="module")
def tight(table_engine):
    """The same runs at 100× tighter tolerances (the ensembles too)."""
    return _reproduction(table_engine, True)


@pytest.fixture(scope="module")
def chaotic():
    """The no-control rows (4 runs)."""
    return reproduce_lorenz(controllers=("no_control",), n_samples=2)


def test_packaged_copy_matches_shared_reference():
    packaged = json.loads(PACKAGED.read_text())
    if SHARED.exists():  # the CI layout: the packaged copy must be the shared reference
        assert packaged == json.loads(SHARED.read_text())
    for table in TABLES:  # and in any case it holds both tables, every controller, both columns
        for ctrl in CONTROLLERS + ("no_control",):
            assert all(len(packaged[table][ctrl][fn]) == 2 for fn in ("J_e", "J_a", "J_u"))


def test_all_runs_completed(base, tight):
    for rep in (base, tight):
        for run in rep.runs.values():
            assert run.result.ok, (run.table, run.controller, run.ic, run.result.status)
        assert set(rep.ensembles) == {(t, "supervisory", ic) for t in TABLES for ic in ICS}
        for key, ens in rep.ensembles.items():
            assert ens.all_completed and ens.n == ENSEMBLE_SIZE, key


@pytest.mark.parametrize("cell", CELLS, ids=[_id(c) for c in CELLS])
def test_cell_within_10_percent_of_paper(base, cell):
    table, ctrl, fn, i = cell
    paper = PAPER[table][ctrl][fn][i]
    cell = base.cell(table, ctrl, fn, ICS[i])
    ours = cell.ours
    if ctrl == "supervisory":  # the ensemble median; the nominal run is within 10 % as well
        assert abs(cell.nominal - paper) <= 0.10 * abs(paper), (cell.nominal, paper)
    else:
        assert ours == base.runs[(table, ctrl, ICS[i])].result.metrics[fn]
    if paper == 0.0:
        assert abs(ours) <= 5e-4, f"paper prints 0, ours {ours!r}"
    else:
        assert abs(ours - paper) <= 0.10 * abs(paper), f"paper {paper}, ours {ours:.6g} ({(ours - paper) / paper:+.1%})"


def test_reproduction_reports_the_same_comparison(base):
    """The comparison object agrees with a direct recomputation from the paper's file."""
    for c in base.cells:
        paper = PAPER[c.table][c.controller][c.functional][ICS.index(c.ic)]
        assert c.paper == paper
        if paper == 0.0:
            assert c.deviation is None
        else:
            assert c.deviation == pytest.approx((c.ours - paper) / abs(paper), rel=1e-12)
        assert c.sensitive == (c.controller == "supervisory")
        assert not c.chaotic
        assert c.ok


@pytest.mark.parametrize("table", TABLES)
@pytest.mark.parametrize("fn", ("J_e", "J_a"))
def test_no_control_rows_have_the_papers_magnitude(chaotic, table, fn):
    for i, ic in enumerate(ICS):
        ours = chaotic.runs[(table, "no_control", ic)].result.metrics[fn]
        paper = PAPER[table]["no_control"][fn][i]
        assert paper / 3 <= ours <= 3 * paper, (ic, ours, paper)
    for ic in ICS:
        assert chaotic.cell(table, "no_control", "J_u", ic).ours == 0.0
        assert chaotic.cell(table, "no_control", fn, ic).chaotic


def _ensemble_median(rep, table, ctrl, fn, ic):
    """The median recomputed from the ensemble's raw values (not from the reported cell)."""
    return float(np.median(rep.ensembles[(table, ctrl, ic)].metrics[fn]))


def _change(base, tight, table, ctrl, fn, ic):
    assert tight.rtol < base.rtol and tight.atol < base.atol
    if ctrl == "supervisory":
        a, b = _ensemble_median(base, table, ctrl, fn, ic), _ensemble_median(tight, table, ctrl, fn, ic)
    else:
        a = base.runs[(table, ctrl, ic)].result.metrics[fn]
        b = tight.runs[(table, ctrl, ic)].result.metrics[fn]
    if b == 0.0:
        return abs(a - b)
    return abs(a - b) / abs(b)


@pytest.mark.parametrize("cell", [c for c in CELLS if c[1] in FIXED], ids=[_id(c) for c in CELLS if c[1] in FIXED])
def test_fixed_controller_cells_converged(base, tight, cell):
    table, ctrl, fn, i = cell
    ch = _change(base, tight, table, ctrl, fn, ICS[i])
    assert ch <= 1e-3, f"relative change {ch:.3e} at rtol={tight.rtol:.3g}, atol={tight.atol:.3g}"


def _supervisory_params():
    return [pytest.param(c, id=_id(c)) for c in CELLS if c[1] == "supervisory"]


@pytest.mark.parametrize("cell", _supervisory_params())
def test_supervisory_cells_converged(base, tight, cell):
    """The ensemble medians converge to 1e-2 (measured <= 7e-4)."""
    table, ctrl, fn, i = cell
    ch = _change(base, tight, table, ctrl, fn, ICS[i])
    assert ch <= 1e-2, f"relative change {ch:.3e} at rtol={tight.rtol:.3g}, atol={tight.atol:.3g}"


@pytest.mark.parametrize("ic", ICS)
def test_supervisory_j_a_is_ill_conditioned(base, ic):
    """Why the supervisory cells are ensemble medians: ulp-level changes of x0 move Table 1's J_a by > 1e-2.

    (Measured: ~3-5 % over 64 members.)  If this ever failed, the single run would be well
    conditioned and the nominal value could be reported instead.
    """
    ens = base.ensembles[("table1_no_disturbance", "supervisory", ic)]
    x0 = L.initial_state(ic)
    dx = np.abs(ens.x0s - x0).max(axis=1)
    assert dx[0] == 0.0 and np.all(dx[1:] <= 1e-14 * np.abs(x0).max())  # the perturbations are tiny
    ja = ens.metrics["J_a"]
    assert (ja.max() - ja.min()) / np.median(ja) > 1e-2


def test_ensemble_member_zero_is_the_nominal_run():
    """Row 0 of each ensemble starts at x0: on the same engine it reproduces the nominal run bit for bit."""
    base = _reproduction("numba", False)
    for (table, ctrl, ic), ens in base.ensembles.items():
        assert ens.engine == "numba"
        for fn in FUNCTIONALS:
            assert ens.metrics[fn][0] == base.runs[(table, ctrl, ic)].result.metrics[fn]


@functools.lru_cache(maxsize=None)
def _fixed_ensemble(table: str, ctrl: str, ic: str):
    """16 numba runs of a fixed controller from x0 and ulp-level perturbations of it."""
    sys_ = L.lorenz_system(table == "table2_disturbance_eq9")
    return perturbation_ensemble(sys_, L.lorenz_supervisors()[ctrl], L.initial_state(ic), (0.0, L.T_FINAL),
                                 n=16, rtol=L.RTOL, atol=L.ATOL)


@pytest.mark.parametrize("cell", CELLS, ids=[_id(c) for c in CELLS])
def test_engines_agree(cell):
    """scipy and numba at the case study's tolerances (rtol 1e-12, atol 1e-14).

    A cell is well conditioned at the 1e-6 level when ulp-level perturbations of x0 move it by
    less than 1e-7 relative (its ensemble spread); the engines must then agree to 1e-6 (measured
    <= 2e-14 on Table 1's fixed rows).  Otherwise (the disturbed runs, whose chaotic master
    amplifies the first step's rounding by ~e^24, and the chattering supervisor) the scipy value
    must lie within the numba ensemble's range widened by its width: the engines differ in the
    last bits of their steps, which is what the perturbation does.
    """
    table, ctrl, fn, i = cell
    ic = ICS[i]
    reps = {e: _reproduction(e, False) for e in ("scipy", "numba")}
    a, b = (reps[e].runs[(table, ctrl, ic)].result.metrics[fn] for e in ("scipy", "numba"))
    ens = (reps["numba"].ensembles[(table, ctrl, ic)] if ctrl == "supervisory"
           else _fixed_ensemble(table, ctrl, ic)).metrics[fn]
    lo, hi = float(ens.min()), float(ens.max())
    assert ens[0] == b  # member 0 is the nominal run
    if (hi - lo) <= 1e-7 * abs(float(np.median(ens))):
        assert abs(a - b) <= 1e-6 * abs(b) or abs(a - b) <= 1e-12, (a, b)
    else:
        w = hi - lo
        assert lo - w <= a <= hi + w, (a, b, lo, hi)
