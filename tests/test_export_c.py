"""The exported C decides as the library does (docs/deployment.md): 10^5 measurement sequences.

Each hypothesis example draws a design (a random partition with empty bands, levels, an output
dimension, a quantization, a period), exports it with ``export_c``, compiles it with
``cc -std=c99 -Wall -Wextra -Werror -pedantic`` and a batch driver, and feeds the C and the library
(``engine/sampling``: ``plan``, ``measured``, ``Decider``) the same measurement sequences: random
ones, and adversarial ones (values exactly on every ``Δ_q`` and ``χ_q`` and one ulp either side,
quantization ties, jumps over several intervals, dwell times that end exactly on a sample).  The
mode and interval sequences must be equal at every sample.
"""

from __future__ import annotations

import math
import subprocess

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import supervisory as sv
from supervisory import ConfigError, SampledSupervisor
from supervisory.analysis.dwell import DwellTimeFunction
from supervisory.analysis.estimates import ExponentialKL
from supervisory.export import export_c

from export_helpers import CC, STRICT, c_decisions, compile_lib, library_plan, py_decisions

pytestmark = pytest.mark.skipif(CC is None, reason="no C compiler cc")

L = 10  # samples per sequence
#: (kind, hypothesis examples, sequences per example): 10^5 sequences in all (with the fixed-mode test)
PLAN = {"hysteresis": (25, 1600), "dwell_const": (20, 1600), "dwell_fn": (15, 1600), "fixed": (5, 1000)}
TOTAL = sum(a * b for a, b in PLAN.values())
assert TOTAL >= 100_000
SEEN = {}

SETTINGS = dict(deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture,
                                       HealthCheck.filter_too_much])


@st.composite
def partitions(draw):
    M = draw(st.integers(1, 4))
    incs = draw(st.lists(st.floats(0.01, 10.0), min_size=M, max_size=M))
    lv = [0.0]
    for d in incs:
        lv.append(lv[-1] + d)
    assume(all(b > a for a, b in zip(lv, lv[1:])))
    entry = []
    for q in range(M):
        if draw(st.integers(0, 4)) == 0:
            entry.append(lv[q])  # an empty band
        else:
            e = lv[q] + draw(st.floats(0.01, 0.99)) * (lv[q + 1] - lv[q])
            entry.append(min(max(e, lv[q]), math.nextafter(lv[q + 1], 0.0)))
    modes = draw(st.lists(st.sampled_from(["a", "b", "c"]), min_size=M + 1, max_size=M + 1))
    return sv.Partition(lv, modes, entry=entry)


@st.composite
def sampling_args(draw, p):
    kind = draw(st.integers(0, 2))
    if kind == 0:
        quant = None
    elif kind == 1:
        quant = draw(st.sampled_from([0.125, 0.01, 1e-3, 0.3]))
    else:
        quant = draw(st.lists(st.sampled_from([0.125, 0.01, 1e-3, 0.3]), min_size=p, max_size=p))
    period = draw(st.sampled_from([2.0 ** -4, 2.0 ** -7, 0.01, 0.1, 1e-3]))
    t0 = draw(st.sampled_from([0.0, 1.0, 0.3, 1e3]))
    return quant, period, t0


def specials(part: sv.Partition, quant) -> np.ndarray:
    lv = list(part.levels)
    base = lv[1:] + list(part.entry) + [0.0]
    out = []
    for v in base:
        out += [v, np.nextafter(v, -np.inf), np.nextafter(v, np.inf)]
    out += [3.0 * lv[-1], 100.0 * lv[-1], 1e-300, 1e300, 0.5 * lv[1]]
    for h in (np.atleast_1d(quant) if quant is not None else ()):
        for v in base:
            m = np.round(v / h)
            for w in (m * h, (m + 0.5) * h, (m - 0.5) * h):
                out += [w, np.nextafter(w, -np.inf), np.nextafter(w, np.inf)]
    return np.abs(np.array(out, dtype=float))


def sequences(rng, part, quant, n: int, p: int) -> np.ndarray:
    """``(n, L, p)`` measured vectors: random, on/around every level, quantization ties, jumps."""
    sp = specials(part, quant)
    top = 1.3 * part.levels[-1]
    S = np.empty((n, L))
    kinds = rng.integers(0, 4, n)
    for i in range(n):
        k = kinds[i]
        if k == 0:  # random
            S[i] = rng.uniform(0.0, top, L)
        elif k == 1:  # adversarial values only
            S[i] = rng.choice(sp, L)
        elif k == 2:  # a random walk with jumps
            steps = rng.normal(0.0, 0.05 * top, L)
            jumps = rng.random(L) < 0.2
            steps[jumps] = rng.uniform(-top, top, jumps.sum())
            S[i] = np.abs(rng.uniform(0, top) + np.cumsum(steps))
        else:  # jumps between far-apart intervals, landing on levels
            lo, hi = sp[sp <= part.levels[1]], sp[sp >= part.levels[-1]]
            S[i] = np.where(np.arange(L) % 2 == 0, rng.choice(hi, L), rng.choice(lo, L))
    Y = np.zeros((n, L, p))
    exact = rng.random((n, L)) < 0.6  # one non-zero component: |y| == s exactly
    comp = rng.integers(0, p, (n, L))
    sign = np.where(rng.random((n, L)) < 0.5, -1.0, 1.0)
    dirs = rng.normal(size=(n, L, p))
    dirs /= np.linalg.norm(dirs, axis=2, keepdims=True)
    Y[:] = dirs * S[:, :, None]
    ii, kk = np.nonzero(exact)
    Y[ii, kk, :] = 0.0
    Y[ii, kk, comp[ii, kk]] = sign[ii, kk] * S[ii, kk]
    return Y


def _compare(tmp_path_factory, sup, part_or_none, kind: str, n: int, p: int, seed: int, mode_names=None):
    d = tmp_path_factory.mktemp(kind)
    export_c(sup, d, name="sup", outputs=p, mode_names=mode_names)
    lib = compile_lib(d)
    spec = sup.spec(mode_names or tuple(dict.fromkeys(sup.inner.partition.modes if part_or_none else
                                                      [sup.inner.mode])))
    t0 = float(np.random.default_rng(seed).choice([0.0, 1.0, 0.3]))
    pl = library_plan(sup, spec, t0, L, p)
    rng = np.random.default_rng(seed)
    part = part_or_none or sv.Partition([1.0], ["x", "y"], entry=0.5)
    Y = sequences(rng, part, sup.quantization, n, p)
    cm, ci = c_decisions(lib, pl.times, Y)
    pm, pi = py_decisions(sup, spec, pl, Y)
    bad = np.argwhere((cm != pm) | (ci != pi))
    assert bad.size == 0, (f"first mismatch at sequence/sample {bad[0]}: C {ci[tuple(bad[0])]}, "
                           f"library {pi[tuple(bad[0])]}", Y[bad[0][0]])
    SEEN[kind] = SEEN.get(kind, 0) + n
    return lib


@settings(max_examples=PLAN["hysteresis"][0], **SETTINGS)
@given(part=partitions(), p=st.integers(1, 3), data=st.data())
def test_hysteresis_c_equals_library(tmp_path_factory, part, p, data):
    quant, period, _t0 = data.draw(sampling_args(p))
    sup = SampledSupervisor(sv.HysteresisSupervisor(part), period, quantization=quant)
    _compare(tmp_path_factory, sup, part, "hysteresis", PLAN["hysteresis"][1], p, data.draw(st.integers(0, 2**31)))


@settings(max_examples=PLAN["dwell_const"][0], **SETTINGS)
@given(part=partitions(), p=st.integers(1, 3), data=st.data())
def test_constant_dwell_c_equals_library(tmp_path_factory, part, p, data):
    quant, period, _t0 = data.draw(sampling_args(p))
    period = data.draw(st.sampled_from([2.0 ** -3, 2.0 ** -5, 0.01]))
    # dwell times that are whole numbers of (power-of-two) periods end exactly on a sample
    mult = data.draw(st.lists(st.integers(1, 4), min_size=part.M + 1, max_size=part.M + 1))
    dwell = [m * period for m in mult]
    if data.draw(st.booleans()):
        dwell[0] = 0.0  # Remark 3
    if data.draw(st.booleans()):
        dwell = [v * data.draw(st.floats(0.3, 3.0)) if q else v for q, v in enumerate(dwell)]
    sup = SampledSupervisor(sv.DwellTimeSupervisor(part, dwell), period, quantization=quant)
    _compare(tmp_path_factory, sup, part, "dwell_const", PLAN["dwell_const"][1], p, data.draw(st.integers(0, 2**31)))


@settings(max_examples=PLAN["dwell_fn"][0], **SETTINGS)
@given(part=partitions(), p=st.integers(1, 2), data=st.data())
def test_closed_form_dwell_function_c_equals_library(tmp_path_factory, part, p, data):
    quant, period, _t0 = data.draw(sampling_args(p))
    bounds = {m: ExponentialKL(data.draw(st.floats(1.2, 4.0)), data.draw(st.floats(0.5, 8.0))) for m in "abc"}
    t_min = data.draw(st.sampled_from([None, 0.01, 0.2]))
    rule = data.draw(st.sampled_from(["corollary1", "remark1"]))
    try:
        fn = DwellTimeFunction(part, bounds, rule=rule, t_min=t_min)
    except ConfigError:
        assume(False)
    sup = SampledSupervisor(sv.DwellTimeSupervisor(part, fn), period, quantization=quant)
    lib = _compare(tmp_path_factory, sup, part, "dwell_fn", PLAN["dwell_fn"][1], p, data.draw(st.integers(0, 2**31)))
    for q in range(part.M + 1):  # the dwell function itself, on and around the levels
        for s in specials(part, None):
            assert lib.sup_dwell(q, s) == fn(q, s), (q, s)


@pytest.mark.parametrize("seed", range(PLAN["fixed"][0]))
def test_fixed_mode_c_equals_library(tmp_path_factory, seed):
    sup = SampledSupervisor(sv.FixedMode("b"), 0.01, quantization=None if seed % 2 else 0.01)
    lib = _compare(tmp_path_factory, sup, None, "fixed", PLAN["fixed"][1], 1 + seed % 3, seed, mode_names=("a", "b"))
    assert lib.sup_mode_name(1) == b"b" and lib.sup_mode_name(2) is None


def test_the_number_of_sequences_compared():
    """Run after the property tests (file order): every sequence of the plan was compared."""
    if set(SEEN) != set(PLAN):
        pytest.skip("only part of the module ran")
    assert sum(SEEN.values()) == TOTAL >= 100_000, SEEN


def test_data_accessors_and_norm(tmp_path):
    part = sv.Partition([0.0, 0.1, 1.0, 5.0], ["a", "b", "c", "a"], entry=0.9)
    sup = SampledSupervisor(sv.HysteresisSupervisor(part), 0.01)
    export_c(sup, tmp_path, name="sup", outputs=3)
    lib = compile_lib(tmp_path)
    assert [lib.sup_level(q) for q in range(4)] == list(part.levels)
    assert [lib.sup_entry(q) for q in range(3)] == list(part.entry)
    assert math.isnan(lib.sup_level(4)) and math.isnan(lib.sup_entry(3))
    assert [lib.sup_mode_of_interval(q) for q in range(4)] == [0, 1, 2, 0]
    from supervisory.engine.logic import norm2

    from export_helpers import dptr
    rng = np.random.default_rng(1)
    for scale in (1e-300, 1e-160, 1.0, 1e150, 1e300):
        for _ in range(200):
            y = rng.normal(size=3) * scale
            assert lib.sup_measure(dptr(y)) == norm2(y)
    for y in ([0.0, 0.0, 0.0], [np.inf, 1.0, 0.0], [1e-320, 0.0, -1e-320]):
        y = np.array(y)
        assert lib.sup_measure(dptr(y)) == norm2(y)


def test_the_generated_files(tmp_path):
    part = sv.Partition([0.0, 0.1, 1.0, 5.0], ["no ctrl", "lin\"ear", "cancellation", "no ctrl"], entry=0.9)
    sup = SampledSupervisor(sv.HysteresisSupervisor(part), 0.01, delay=0.005, quantization=1e-4)
    export_c(sup, tmp_path, name="lorenz_sup", outputs=3)
    assert sorted(f.name for f in tmp_path.iterdir()) == ["README.md", "lorenz_sup.c", "lorenz_sup.h"]
    from supervisory.core.fingerprint import supervisor_fingerprint

    readme = (tmp_path / "README.md").read_text()
    assert supervisor_fingerprint(sup) in readme and sv.__version__ in readme
    c = (tmp_path / "lorenz_sup.c").read_text() + (tmp_path / "lorenz_sup.h").read_text()
    includes = sorted({ln.split()[1] for ln in c.splitlines() if ln.startswith("#include")})
    assert includes == ['"lorenz_sup.h"', "<math.h>", "<stdint.h>"]
    assert not any(w in c for w in ("malloc", "calloc", "realloc", "free("))  # no heap
    file_scope = [ln for ln in c.splitlines() if ln.startswith("static ") and "(" not in ln]
    assert file_scope and all(" const " in ln for ln in file_scope), file_scope  # data, no mutable globals
    assert "static const double lorenz_sup_levels[4]" in c and "\"lin\\\"ear\"" in c
    # the README's control loop compiles against the header
    ex = tmp_path / "loop.c"
    readme_c = readme.split("```c")[2].split("```")[0]
    ex.write_text("static double t0 = 0.0;\nstatic void wait_until(double t) { (void)t; }\n"
                  "static void read_outputs(double *y) { y[0] = 1.0; y[1] = y[2] = 0.0; }\n"
                  "static void apply_mode_after(int m, double d) { (void)m; (void)d; }\n"
                  + readme_c.replace("void control_loop(void)", "void control_loop(void);\nvoid control_loop(void)"))
    p = subprocess.run([CC, *STRICT, "-c", "-I", str(tmp_path), "-o", str(tmp_path / "loop.o"), str(ex)],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr


def test_32_bit_build_compiles_when_the_compiler_can(tmp_path):
    """``-m32``: on this machine cc compiles for i386 but has no 32-bit C library to link (docs/deployment.md)."""
    probe = subprocess.run([CC, "-m32", "-x", "c", "-c", "-o", str(tmp_path / "probe.o"), "-"],
                           input="#include <math.h>\n#include <stdint.h>\nint x;\n", capture_output=True, text=True)
    if probe.returncode != 0:
        # no 32-bit C library headers on this machine: the docs must say so (issue 17)
        from pathlib import Path

        doc = (Path(__file__).resolve().parents[1] / "docs" / "deployment.md").read_text()
        assert "-m32" in doc and "32-bit" in doc
        return
    part = sv.Partition([0.0, 0.1, 1.0, 5.0], ["a", "b", "c", "a"], entry=0.9)
    fn = DwellTimeFunction(part, {m: ExponentialKL(2.0, 1.0) for m in "abc"}, t_min=0.01)
    for inner in (sv.HysteresisSupervisor(part), sv.DwellTimeSupervisor(part, fn), sv.FixedMode("a")):
        export_c(SampledSupervisor(inner, 0.01, quantization=1e-3), tmp_path, name="sup", outputs=2)
        p = subprocess.run([CC, *STRICT, "-m32", "-msse2", "-mfpmath=sse", "-ffp-contract=off", "-c",
                            "-o", str(tmp_path / "sup32.o"), str(tmp_path / "sup.c")], capture_output=True, text=True)
        assert p.returncode == 0, p.stderr
