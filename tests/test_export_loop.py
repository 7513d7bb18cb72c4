"""The exported supervisor in the loop (docs/deployment.md): C decisions inside the library's runs,
the FMU simulated by FMPy, the CLI, and the bad input of ``export_c`` / ``export_fmu``.

Closed loop: ``engine/sampling.SampledRun`` takes its ``Decider`` and ``measured`` from the module;
the test swaps in a decider that hands the measured vector (noise included, before quantization)
to the compiled C and returns the C's interval, and checks that the Lorenz and pendulum runs are
bit-identical to the library's own (switch log, per-sample record and metrics).
"""

from __future__ import annotations

import ctypes
import dataclasses
import os
import stat
import zipfile

import numpy as np
import pytest

import supervisory as sv
from supervisory import ConfigError, SampledSupervisor
from supervisory.cases import lorenz as LZ
from supervisory.cases import pendulum as PD
from supervisory.engine import sampling
from supervisory.export import export_c, export_fmu

from export_helpers import CC, State, compile_lib, dptr

pytestmark = pytest.mark.skipif(CC is None, reason="no C compiler cc")
TOL = dict(engine="scipy", rtol=1e-9, atol=1e-12)


def _cases():
    lz = (LZ.lorenz_system(), SampledSupervisor(LZ.lorenz_supervisors()["supervisory"], 1e-2, noise=2e-2,
                                                  quantization=1e-3, seed=3), LZ.initial_state("ic7"), (0.0, 4.0))
    pd = (PD.pendulum_system(), SampledSupervisor(PD.pendulum_supervisors()["hybrid"], 1e-2, noise=1e-2,
                                                    quantization=1e-3, seed=5), PD.X0, (0.0, 4.0))
    return {"lorenz": lz, "pendulum": pd}


class _Spy:
    """``sampling.measured`` that also keeps the vector it measured (noise included, before Q)."""

    def __init__(self):
        self.y = None
        self.log = []
        self._orig = sampling.measured

    def __call__(self, pl, k, y):
        v = np.array(y, dtype=float)
        if pl.noise is not None:
            v = v + pl.noise[k]
        self.y = np.ascontiguousarray(v)
        self.log.append((float(pl.times[k]), self.y.copy()))
        return self._orig(pl, k, y)


def _c_decider(lib, spy):
    class CDecider:
        """The C supervisor behind the library's Decider interface (docs/sampled.md)."""

        made = []

        def __init__(self, spec, dwell_of):
            CDecider.made.append(self)
            self.spec = spec
            self.st = State()
            self.q = -1
            self.calls = 0

        def _sync(self, s, mode):
            assert lib.sup_measure(dptr(spy.y)) == s  # the C measures the library's ŝ_k
            self.q = lib.sup_interval(ctypes.byref(self.st))
            assert mode == int(self.spec.mode_index[self.q])
            self.calls += 1
            return self.q

        def first(self, t, s):
            return self._sync(s, lib.sup_init(ctypes.byref(self.st), t, dptr(spy.y)))

        def rule(self, t, s):  # the counterfactual on the exact s(t_k): a copy of the state
            st2 = State.from_buffer_copy(self.st)
            lib.sup_step_s(ctypes.byref(st2), t, s)
            return lib.sup_interval(ctypes.byref(st2))

        def decide(self, t, s):
            return self._sync(s, lib.sup_step(ctypes.byref(self.st), t, dptr(spy.y)))

    return CDecider


def _same(a, b, where):
    if dataclasses.is_dataclass(a):
        for f in dataclasses.fields(a):
            _same(getattr(a, f.name), getattr(b, f.name), f"{where}.{f.name}")
    elif isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        assert np.asarray(a).dtype == np.asarray(b).dtype and np.array_equal(a, b, equal_nan=True), where
    elif isinstance(a, float):
        assert (a == b) or (np.isnan(a) and np.isnan(b)), (where, a, b)
    else:
        assert a == b, where


@pytest.mark.parametrize("case", ["lorenz", "pendulum"])
def test_closed_loop_with_the_c_deciding_is_bit_identical(case, tmp_path, monkeypatch):
    system, sup, x0, span = _cases()[case]
    ref = sv.simulate(system, sup, x0, span, **TOL)
    p = int(np.asarray(system.output(np.asarray(x0, dtype=float))).size)
    export_c(sup, tmp_path, name="sup", outputs=p, mode_names=tuple(system.modes))
    lib = compile_lib(tmp_path)
    spy = _Spy()
    monkeypatch.setattr(sampling, "measured", spy)
    cdec = _c_decider(lib, spy)
    monkeypatch.setattr(sampling, "Decider", cdec)
    r = sv.simulate(system, sup, x0, span, **TOL)
    monkeypatch.undo()
    assert len(cdec.made) == 1 and cdec.made[0].calls == len(spy.log)  # the C took every decision
    assert len(spy.log) == ref.metrics["n_samples"] == 401
    assert ref.metrics["n_switches"] >= 2 and ref.metrics["noise_flips"] >= 0
    _same(ref.switches, r.switches, "switches")
    _same(ref.sampled, r.sampled, "sampled")
    assert list(ref.metrics) == list(r.metrics)
    for k in ref.metrics:
        _same(ref.metrics[k], r.metrics[k], f"metrics[{k!r}]")
    _same(ref.x, r.x, "x")
    assert ref.status == r.status


def _measured_inputs(system, sup, x0, span, monkeypatch):
    """A library run and the measured vectors at its samples (the FMU's input signals)."""
    spy = _Spy()
    monkeypatch.setattr(sampling, "measured", spy)
    r = sv.simulate(system, sup, x0, span, **TOL)
    monkeypatch.undo()
    return r, np.array([t for t, _ in spy.log]), np.array([y for _, y in spy.log])


@pytest.mark.parametrize("case", ["lorenz", "pendulum"])
def test_fmu_validates_and_fmpy_gives_the_library_mode_sequence(case, tmp_path, monkeypatch):
    import fmpy  # in the test extra: a missing FMPy fails, never skips
    from fmpy.validation import validate_fmu

    system, sup, x0, span = _cases()[case]
    r, t, Y = _measured_inputs(system, sup, x0, span, monkeypatch)
    p = Y.shape[1]
    fmu = export_fmu(sup, tmp_path / f"{case}.fmu", name=f"{case}_sup", outputs=p, mode_names=tuple(system.modes))
    assert validate_fmu(str(fmu)) == []
    md = fmpy.read_model_description(str(fmu))
    assert md.fmiVersion == "2.0" and md.coSimulation is not None
    assert md.defaultExperiment.stepSize == str(sup.period) or float(md.defaultExperiment.stepSize) == sup.period
    with zipfile.ZipFile(fmu) as z:
        names = set(z.namelist())
    assert {f"sources/{case}_sup.c", f"sources/{case}_sup.h", f"sources/{case}_sup_fmi2.c",
            f"binaries/linux64/{case}_sup.so", "modelDescription.xml"} <= names
    # the measured vectors as a sample-and-hold signal: (t_k, y_{k-1}), (t_k, y_k): FMPy reads y_k at t_k exactly
    rows = [(t[0], *Y[0])]
    for k in range(1, len(t)):
        rows += [(t[k], *Y[k - 1]), (t[k], *Y[k])]
    sig = np.array(rows, dtype=[("time", float)] + [(f"y[{i + 1}]", float) for i in range(p)])
    res = fmpy.simulate_fmu(str(fmu), start_time=0.0, stop_time=float(t[-1]), step_size=sup.period,
                            output_interval=sup.period, input=sig, output=["mode", "interval"])
    decided = r.sampled.decided
    # row 0: the decision at t_0 (initialization); row j >= 1, recorded at t_j: the decision at t_{j-1}
    assert len(res) == len(decided)
    np.testing.assert_array_equal(res["interval"][0], decided[0])
    np.testing.assert_array_equal(res["interval"][1:], np.r_[decided[0], decided[1:-1]])
    spec = sup.spec(tuple(system.modes))
    np.testing.assert_array_equal(res["mode"][1:], spec.mode_index[np.r_[decided[0], decided[1:-1]]])
    assert len(set(decided.tolist())) >= 2


# ----------------------------------------------------------------------------------------------- bad input

PART = sv.Partition([0.0, 0.1, 1.0, 5.0], ["a", "b", "c", "a"], entry=0.9)


def _sampled(inner=None, **kw):
    return SampledSupervisor(inner or sv.HysteresisSupervisor(PART), 0.01, **kw)


def _assert_untouched(tmp_path, before):
    after = sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*"))
    assert after == before, after


@pytest.mark.parametrize("fn", ["c", "fmu"])
@pytest.mark.parametrize("bad, field", [
    (dict(supervisor=sv.HysteresisSupervisor(PART)), "supervisor"),
    (dict(supervisor=_sampled(sv.DwellTimeSupervisor(PART, lambda q, s: 0.1 + s))), "supervisor.inner.dwell"),
    (dict(name="9lives"), "name"),
    (dict(name="my-sup"), "name"),
    (dict(name="int"), "name"),
    (dict(name="fmi2Sup"), "name"),
    (dict(outputs=3, supervisor=_sampled(quantization=[0.1, 0.1])), "outputs"),
    (dict(outputs=0), "outputs"),
    (dict(mode_names=("a", "b")), "mode_names"),
])
def test_bad_input_is_a_config_error_naming_it_and_writes_nothing(tmp_path, fn, bad, field):
    kw = dict(bad)
    sup = kw.pop("supervisor", _sampled())
    before = sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*"))
    target = tmp_path / ("out" if fn == "c" else "out.fmu")
    with pytest.raises(ConfigError) as ei:
        (export_c if fn == "c" else export_fmu)(sup, target, **kw)
    assert ei.value.field == field, ei.value
    _assert_untouched(tmp_path, before)


def test_a_dwell_function_without_closed_form_is_refused(tmp_path):
    from supervisory.analysis.dwell import DwellTimeFunction
    from supervisory.analysis.estimates import ExponentialKL, KLBound

    bounds = {m: ExponentialKL(2.0, 1.0) for m in "abc"}
    fn = DwellTimeFunction(PART, bounds, t_min=0.01, method="numeric")
    with pytest.raises(ConfigError, match="no closed form") as ei:
        export_c(_sampled(sv.DwellTimeSupervisor(PART, fn)), tmp_path / "o")
    assert ei.value.field == "supervisor.inner.dwell"
    kl = KLBound(lambda s, t: 2.0 * s * np.exp(-t))
    fn2 = DwellTimeFunction(PART, {"a": kl, "b": bounds["b"], "c": bounds["c"]}, t_min=0.01)
    with pytest.raises(ConfigError, match="T_3 .mode 'a'. has no closed form"):
        export_c(_sampled(sv.DwellTimeSupervisor(PART, fn2)), tmp_path / "o")
    assert not (tmp_path / "o").exists()


def test_a_non_writable_directory(tmp_path):
    if os.geteuid() == 0:  # root writes into read-only directories: the next test covers root
        return test_a_directory_the_system_refuses_even_to_root()
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(stat.S_IRUSR | stat.S_IXUSR)
    try:
        for f, target, field in ((export_c, ro / "x", "directory"), (export_fmu, ro / "x.fmu", "path")):
            with pytest.raises(ConfigError) as ei:
                f(_sampled(), target)
            assert ei.value.field == field
        assert list(ro.iterdir()) == []
    finally:
        ro.chmod(stat.S_IRWXU)


def test_a_directory_the_system_refuses_even_to_root():
    for f, target, field in ((export_c, "/proc/supervisory-x17", "directory"),
                             (export_fmu, "/proc/supervisory-x17.fmu", "path")):
        with pytest.raises(ConfigError) as ei:
            f(_sampled(), target)
        assert ei.value.field == field
        assert not os.path.exists(target)


def test_not_a_directory_and_not_an_fmu_path(tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(ConfigError) as ei:
        export_c(_sampled(), tmp_path / "file")
    assert ei.value.field == "directory"
    with pytest.raises(ConfigError) as ei:
        export_c(_sampled(), tmp_path / "file" / "below")
    assert ei.value.field == "directory"
    with pytest.raises(ConfigError) as ei:
        export_fmu(_sampled(), tmp_path)
    assert ei.value.field == "path"
    with pytest.raises(ConfigError) as ei:
        export_fmu(_sampled(), tmp_path / "x.zip")
    assert ei.value.field == "path"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]


def test_a_failed_compilation_leaves_nothing(tmp_path):
    with pytest.raises(ConfigError) as ei:
        export_fmu(_sampled(), tmp_path / "x.fmu", compiler="false")
    assert ei.value.field == "compiler"
    with pytest.raises(ConfigError) as ei:
        export_fmu(_sampled(), tmp_path / "x.fmu", compiler="no-such-cc-17")
    assert ei.value.field == "compiler"
    assert list(tmp_path.iterdir()) == []


def test_export_replaces_the_files_in_an_existing_directory(tmp_path):
    (tmp_path / "keep.txt").write_text("mine")
    export_c(_sampled(), tmp_path, name="a")
    export_c(_sampled(quantization=0.5), tmp_path, name="a")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["README.md", "a.c", "a.h", "keep.txt"]
    assert "0.5" in (tmp_path / "README.md").read_text()


# ------------------------------------------------------------------------------------------------------ CLI

SCENARIO = """
name = "Lorenz, sampled"
[system]
case = "lorenz"
[supervisor]
kind = "hysteresis"
entry_ratio = 0.99
{sampled}
[run]
x0 = [0.1, 0.0, 0.0, -1.0, 1.0, -1.0]
t_span = [0.0, 3.0]
engine = "scipy"
"""


def test_cli_export_c_and_fmu(tmp_path, capsys):
    from supervisory.app.cli import main

    f = tmp_path / "s.toml"
    f.write_text(SCENARIO.format(sampled="period = 0.01\nquantization = 1e-4"))
    assert main(["export", "c", str(f), "--out", str(tmp_path / "c"), "--name", "lorenz_sup"]) == 0
    assert sorted(p.name for p in (tmp_path / "c").iterdir()) == ["README.md", "lorenz_sup.c", "lorenz_sup.h"]
    h = (tmp_path / "c" / "lorenz_sup.h").read_text()
    assert "#define LORENZ_SUP_N_OUTPUTS 3" in h  # the system's output dimension
    assert main(["export", "fmu", str(f), "--out", str(tmp_path / "l.fmu")]) == 0
    assert zipfile.is_zipfile(tmp_path / "l.fmu")
    capsys.readouterr()
    cont = tmp_path / "cont.toml"
    cont.write_text(SCENARIO.format(sampled=""))
    for args, msg in ((["export", "c", str(cont), "--out", str(tmp_path / "x")], "scenario.supervisor"),
                      (["export", "c", str(f), "--out", str(tmp_path / "y"), "--name", "a b"], "--name"),
                      (["export", "fmu", str(f), "--out", str(tmp_path)], "--out")):
        assert main(args) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"error: {msg}") and err.count("\n") == 1, err
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists()
