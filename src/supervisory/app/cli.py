"""The ``supervisory`` command line: argument parsing, the commands, the one-line error handling.

Commands: ``reproduce lorenz|pendulum`` (the paper's case studies: tables and
figures), ``analyze pendulum|lorenz`` (the analysis toolkit's report), ``sweep``
(Monte-Carlo sweeps), ``run`` (TOML scenarios), ``export c|fmu`` (a scenario's sampled supervisor as
C source or an FMU), ``report`` (one self-contained HTML file
of a case study or a scenario) and ``bench`` (benchmarks).  Long jobs show a live progress
line on stderr (:mod:`supervisory.app.progress`).  What
they print is drawn by :mod:`supervisory.app.render`.  User mistakes print one line
``error: ...`` on stderr and exit with code 2; ``--debug`` shows the traceback instead.

Only typer/click (and the package's light core, numpy) are imported at module
import time; scipy and matplotlib are imported when a command runs, so
``supervisory --help`` is fast.
"""

from __future__ import annotations

import re
import sys
import traceback
from pathlib import Path
from typing import Any, List, Optional

import typer

__all__ = ["app", "main", "DEFAULT_ENGINE", "CASES", "FORMATS"]

from . import render
from ..cases import CASES as _REGISTRY
from ..paper.reproduce import DEFAULT_ENGINE  # the one place the default engine is set

CASES = tuple(_REGISTRY)
FORMATS = ("table", "json", "csv", "markdown")
ANALYZE_FORMATS = ("table", "json", "markdown")

app = typer.Typer(
    name="supervisory",
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,  # help texts are plain: "[default: ./out/CASE]" is shown, not read as markup
    help="Supervisory switching control: simulate, reproduce the paper's case studies, analyze, benchmark.",
)


class _UserError(Exception):
    """A bad command-line value (printed as one line, exit code 2)."""


def _optional_module(name: str, command: str):
    import importlib

    try:
        return importlib.import_module(name)
    except ModuleNotFoundError as exc:
        if exc.name == name:
            raise _UserError(f"{command}: not available in this installation ({name} is missing)") from None
        raise


@app.callback()
def _root(
    debug: bool = typer.Option(False, "--debug", help="Show the full traceback on errors."),
    quiet: bool = typer.Option(False, "--quiet", help="No progress display on stderr (also after the command)."),
) -> None:
    """Supervisory switching control (Efimov, Panteley & Loría): dwell-time and hysteresis supervisors."""


# ----------------------------------------------------------------------------- helpers


def _choice(value: str, choices: tuple[str, ...], field: str) -> str:
    v = value.strip().lower()
    if v not in choices:
        raise _UserError(f"{field}: unknown value {value!r}; choose one of {', '.join(choices)}")
    return v


def _engine(value: str) -> str:
    return _choice(value, ("numba", "scipy"), "--engine")


def _numbers(text: str | None, option: str, empty: str = "needs at least one number") -> tuple[float, ...] | None:
    """A comma- (or semicolon-) separated list of numbers, or ``None`` when the option was not given."""
    if text is None:
        return None
    try:
        vals = tuple(float(v) for v in text.replace(";", ",").split(",") if v.strip())
    except ValueError:
        raise _UserError(f"{option}: expected comma-separated numbers, got {text!r}") from None
    if not vals:
        raise _UserError(f"{option}: {empty}")
    return vals


def _ratios(text: str | None) -> tuple[float, ...] | None:
    return _numbers(text, "--ratios", "needs at least one entry ratio")


def _writable_dir(path: Path, option: str) -> None:
    """Create ``path`` (a directory) now, so a bad ``--out`` fails before the runs, not after them."""
    import os

    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise _UserError(f"{option}: cannot create the directory {str(path)!r}: {exc.strerror or exc}") from None
    if not os.access(path, os.W_OK | os.X_OK):
        raise _UserError(f"{option}: the directory {str(path)!r} is not writable")


#: ``--quiet`` anywhere before ``bench``/``--`` (like ``--debug``): no progress display, no notices.
_QUIET = [False]


def _progress(title: str, fmt: str = "table", unit: str = "steps", capture_stderr: bool = False):
    """The live progress line of a command (app/progress.py): on a terminal, for tables and Markdown, without --quiet."""
    from .progress import QUIET_FORMATS, Progress

    return Progress(title, enabled=not _QUIET[0] and fmt not in QUIET_FORMATS, console=render.console(stderr=True),
                    unit=unit, capture_stderr=capture_stderr)


# ----------------------------------------------------------------------------- commands


@app.command()
def reproduce(
    case: str = typer.Argument(..., metavar="CASE", help="lorenz (Tables 1–2, Figs. 3–4) or pendulum (Fig. 2)."),
    out: Optional[Path] = typer.Option(None, "--out", "-o", help="Directory for the figures [default: ./out/CASE]."),
    fmt: str = typer.Option("table", "--format", "-f", help="table, json, csv or markdown."),
    entry_ratio: Optional[float] = typer.Option(
        None, "--entry-ratio", help="Entry ratio r, χ_q = r·Δ_(q+1) [default: the case's, see docs]."),
    entry_sweep: bool = typer.Option(False, "--entry-sweep", help="Lorenz: show how the supervisory rows change "
                                                                 "with the entry ratio."),
    ratios: Optional[str] = typer.Option(None, "--ratios", help="Entry ratios for --entry-sweep, e.g. 0.9,0.95,0.99."),
    engine: str = typer.Option(DEFAULT_ENGINE, "--engine", help="numba or scipy."),
    rtol: Optional[float] = typer.Option(None, "--rtol", help="Relative tolerance [default: the case's]."),
    atol: Optional[float] = typer.Option(None, "--atol", help="Absolute tolerance [default: the case's]."),
    convergence: bool = typer.Option(False, "--convergence", help="Lorenz: rerun at 100× tighter tolerances and "
                                                                 "report each cell's change."),
    ensemble: Optional[int] = typer.Option(
        None, "--ensemble", min=0, max=10**6, help="Lorenz: runs per supervisory cell (median over ulp-perturbed initial states; "
                                 "0 = the single run) [default: 64]."),
    figures: bool = typer.Option(True, "--figures/--no-figures", help="Write PNG figures under --out."),
    disturbance: bool = typer.Option(True, "--disturbance/--no-disturbance",
                                     help="Pendulum: apply d = 0.05 sin(0.3 t) as in the paper."),
) -> None:
    """Reproduce a case study of the paper: tables (paper vs ours) and figures."""
    case = _choice(case, CASES, "CASE")
    fmt = _choice(fmt, FORMATS, "--format")
    engine = _engine(engine)
    sweep_ratios = _ratios(ratios)
    if case == "pendulum" and (entry_sweep or convergence or sweep_ratios is not None or ensemble is not None):
        raise _UserError("--entry-sweep, --ratios, --convergence and --ensemble apply to the lorenz case only")
    out_dir = Path("out") / case if out is None else out
    if figures:
        _writable_dir(out_dir, "--out")
    from ..paper import reproduce as R

    console = render.console()
    written: list[Path] = []
    with _progress(f"reproduce {case}", fmt) as pr:
        if case == "lorenz" and entry_sweep:
            rep = R.lorenz_entry_sweep(sweep_ratios or R.DEFAULT_SWEEP_RATIOS, engine=engine, rtol=rtol,
                                       atol=atol, progress=pr.stages(),
                                       ensemble=R.ENSEMBLE_SIZE if ensemble is None else ensemble)
            if figures:
                from ..paper.figures import write_sweep_figure

                pr.stage(f"writing the figure under {out_dir}")
                written.append(write_sweep_figure(rep, out_dir))
        elif case == "lorenz":
            rep = R.reproduce_lorenz(entry_ratio, engine=engine, rtol=rtol, atol=atol, convergence=convergence,
                                     progress=pr.stages(),
                                     ensemble=R.ENSEMBLE_SIZE if ensemble is None else ensemble)
            if figures:
                from ..paper.figures import write_lorenz_figures

                pr.stage(f"writing the figures under {out_dir}")
                written = write_lorenz_figures(rep, out_dir)
        else:
            rep = R.reproduce_pendulum(entry_ratio, disturbed=disturbance, engine=engine, rtol=rtol, atol=atol,
                                       progress=pr.stages())
            if figures:
                from ..paper.figures import write_pendulum_figures

                pr.stage(f"writing the figures under {out_dir}")
                written = write_pendulum_figures(rep, out_dir)
    render.reproduction(rep, fmt, console, written)
    if written and fmt in ("table", "markdown"):
        console.print(f"Figures written under {out_dir}: " + ", ".join(p.name for p in written), markup=False)


@app.command()
def robustness(
    case: str = typer.Argument(..., metavar="CASE", help="lorenz (Tables 1–2 and the hysteresis margin) or pendulum "
                                                         "(the hybrid observer)."),
    out: Optional[Path] = typer.Option(None, "--out", "-o", help="Directory for the figures [default: ./out/CASE]."),
    fmt: str = typer.Option("table", "--format", "-f", help="table, json, csv or markdown."),
    engine: str = typer.Option("numba", "--engine", help="numba or scipy (slow: thousands of samples per run)."),
    ensemble: int = typer.Option(16, "--ensemble", min=1, max=10**5, help="Runs per cell (median)."),
    periods: Optional[str] = typer.Option(None, "--periods", help="Sample periods, e.g. 1e-4,1e-3,1e-2 "
                                                                  "[default: the study's]."),
    noise: Optional[str] = typer.Option(None, "--noise", help="Noise standard deviations, e.g. 0,1e-3."),
    design: Optional[str] = typer.Option(None, "--design", help="Lorenz: oat (one factor at a time, the default) or "
                                                                "full (every combination)."),
    hold: bool = typer.Option(True, "--hold/--no-hold", help="Include the held-control cells."),
    chatter: bool = typer.Option(True, "--chatter/--no-chatter", help="Lorenz: also the hysteresis-margin study."),
    seed: int = typer.Option(1, "--seed", min=0, max=2**63 - 1, help="Member k draws its noise with seed + k."),
    figures: bool = typer.Option(True, "--figures/--no-figures", help="Write PNG figures under --out."),
) -> None:
    """What sampling, noise, quantization, delay and held control do to the paper's results (docs/robustness.md)."""
    case = _choice(case, CASES, "CASE")
    fmt = _choice(fmt, FORMATS, "--format")
    engine = _engine(engine)
    if design is not None and case != "lorenz":
        raise _UserError("--design applies to the lorenz case only (the pendulum study is a full grid)")
    design = _choice(design or "oat", ("oat", "full"), "--design")
    grid = {k: v for k, v in (("periods", _numbers(periods, "--periods")), ("noise", _numbers(noise, "--noise")))
            if v is not None}
    for v in grid.get("periods", ()):
        if not v > 0 or v != v or v == float("inf"):
            raise _UserError(f"--periods: each period must be a finite number > 0, got {v:g}")
    for v in grid.get("noise", ()):
        if not v >= 0 or v == float("inf"):
            raise _UserError(f"--noise: each standard deviation must be a finite number >= 0, got {v:g}")
    out_dir = Path("out") / case if out is None else out
    if figures:
        _writable_dir(out_dir, "--out")
    from ..paper import robustness as RB

    holds = (False, True) if hold else (False,)
    written: list[Path] = []
    with _progress(f"robustness {case}", fmt, unit="runs") as pr:
        if case == "lorenz":
            settings = RB.lorenz_settings(design, holds=holds, **grid)
            rep = RB.lorenz_robustness(settings, design=design + (", custom grid" if grid else ""), ensemble=ensemble,
                                       seed=seed, engine=engine, chatter=chatter, progress=pr.stages(),
                                       runs_done=pr.chunks())
        else:
            from ..paper.robustness_pendulum import pendulum_robustness

            rep = pendulum_robustness(ensemble=ensemble, seed=seed, engine=engine, holds=holds, **grid,
                                      progress=pr.stages(), runs_done=pr.chunks())
        if figures:
            from ..paper.robustness_figures import write_robustness_figures

            pr.stage(f"writing the figures under {out_dir}")
            written = write_robustness_figures(rep, out_dir)
    from .render_robustness import print_robustness

    console = render.console()
    print_robustness(rep, fmt, console, written)
    if written and fmt in ("table", "markdown"):
        console.print(f"Figures written under {out_dir}: " + ", ".join(p.name for p in written), markup=False)


@app.command()
def analyze(
    case: str = typer.Argument(..., metavar="CASE", help="pendulum or lorenz."),
    fmt: str = typer.Option("table", "--format", "-f", help="table, json or markdown."),
) -> None:
    """Stability and performance analysis of a case study (bounds, dwell times, partition checks)."""
    case = _choice(case, ("pendulum", "lorenz"), "CASE")
    fmt = _choice(fmt, ANALYZE_FORMATS, "--format")
    A = _optional_module("supervisory.paper.report", "analyze")

    with _progress(f"analyze {case}", fmt) as pr:
        report = A.analyze_case(case, progress=pr.stages())
    text = A.render(report, fmt)
    sys.stdout.write(text if text.endswith("\n") else text + "\n")


SWEEP_CASES = ("lorenz",)


_SCHEDULER_SCHEMES = ("tcp", "tls")
_HOST = re.compile(r"[A-Za-z0-9](?:[A-Za-z0-9.-]*[A-Za-z0-9])?|\[[0-9A-Fa-f:.]+\]")


def _scheduler(value: str | None) -> tuple[str, Any] | None:
    """``--scheduler`` checked before any work: ``("local", N)``, ``("address", "tcp://host:port")`` or ``None``."""
    if value is None:
        return None
    import os

    v = value.strip()
    usage = "give tcp://host:port (or tls://host:port) for a running Dask scheduler, or local:N"
    if v.startswith("local:"):
        try:
            nw = int(v[6:])
        except ValueError:
            raise _UserError(f"--scheduler: local:N needs a number of workers, got {value!r}") from None
        top = 4 * (os.cpu_count() or 1)
        if not 1 <= nw <= top:
            raise _UserError(f"--scheduler: local:N needs 1 <= N <= {top} (4 per CPU here), got {nw}")
        return "local", nw
    scheme, sep, rest = v.partition("://")
    if not sep or scheme not in _SCHEDULER_SCHEMES:
        raise _UserError(f"--scheduler: {value!r} is not a scheduler address; {usage}")
    host, colon, port = rest.rpartition(":")
    if not colon or not _HOST.fullmatch(host) or not port.isdigit() or not 1 <= int(port) <= 65535:
        raise _UserError(f"--scheduler: {value!r} needs a host and a port 1..65535 ({scheme}://host:port); {usage}")
    return "address", v


def _dask_client(scheduler: str | None):
    """``(client, cluster)`` for ``--scheduler`` (``tcp://host:port`` or ``local:N``), or ``(None, None)``."""
    spec = _scheduler(scheduler)
    if spec is None:
        return None, None
    dd = _optional_module("distributed", "--scheduler")
    kind, arg = spec
    if kind == "local":
        cluster = dd.LocalCluster(n_workers=arg, threads_per_worker=1, processes=True, dashboard_address=None)
        return dd.Client(cluster), cluster
    try:
        return dd.Client(arg, timeout="10s"), None
    except (OSError, ValueError, TypeError) as exc:
        raise _UserError(f"--scheduler: cannot reach {arg!r} ({type(exc).__name__}: {_one_line(exc)})") from None


@app.command()
def sweep(
    case: str = typer.Argument(..., metavar="CASE", help="lorenz: master as in (7), slave uniform in [-15, 15]^3."),
    runs: int = typer.Option(1000, "--runs", "-n", min=1, max=2**31 - 1, help="Number of initial states."),
    ratios: str = typer.Option("0.99", "--ratios", help="Entry ratios of the supervisors to compare, e.g. 0.95,0.99."),
    fixed: bool = typer.Option(False, "--fixed/--no-fixed", help="Also run the fixed cancellation and linear modes."),
    horizon: float = typer.Option(30.0, "--horizon", help="T: the runs cover [0, T]."),
    disturbance: bool = typer.Option(False, "--disturbance/--no-disturbance", help="Apply the disturbance (9)."),
    seed: int = typer.Option(0, "--seed", min=0, max=2**63 - 1, help="Seed of the initial states."),
    chunk: int = typer.Option(256, "--chunk", min=1, max=2**31 - 1,
                              help="Runs per chunk (the unit of work and of the store)."),
    store: Optional[Path] = typer.Option(None, "--store", help="Zarr store: results chunk by chunk, resumable."),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help="A Dask scheduler address (tcp://host:port), "
                                            "or local:N for a local cluster of N worker processes (default: run here)."),
    engine: str = typer.Option("numba", "--engine", help="numba or scipy."),
    rtol: float = typer.Option(1e-9, "--rtol"),
    atol: float = typer.Option(1e-12, "--atol"),
    fmt: str = typer.Option("table", "--format", "-f", help="table, json, csv or markdown."),
) -> None:
    """Monte-Carlo sweep of a case study: many initial states, several supervisors, locally or on Dask."""
    case = _choice(case, SWEEP_CASES, "CASE")
    fmt = _choice(fmt, FORMATS, "--format")
    engine = _engine(engine)
    rs = _ratios(ratios)
    if not rs:
        raise _UserError("--ratios: give at least one entry ratio")
    if runs < 1:
        raise _UserError(f"--runs: must be at least 1, got {runs}")
    _scheduler(scheduler)
    import numpy as np

    from ..cases import lorenz as L
    from ..scale.sweeps import sweep as run_sweep

    sups = {f"r={r:g}": L.lorenz_supervisors(r)["supervisory"] for r in rs}
    if fixed:
        base = L.lorenz_supervisors(rs[0])
        sups.update(cancellation=base["cancellation"], linear=base["linear"])
    rng = np.random.default_rng(seed)
    X = np.column_stack([np.tile(L.MASTER0, (runs, 1)), rng.uniform(-15.0, 15.0, (runs, 3))])
    system = L.lorenz_system(disturbance)
    client, cluster = _dask_client(scheduler)
    try:
        with _progress(f"sweep {case}: {runs} runs x {len(sups)} supervisors", fmt, unit="chunks") as pr:
            res = run_sweep(system, sups, X, (0.0, horizon), chunk=chunk,
                            store=None if store is None else str(store), client=client, engine=engine,
                            progress=pr.chunks(runs_per_step=min(chunk, runs)), rtol=rtol, atol=atol)
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
    render.sweep_summary(res, fmt, f"sweep {case}: {runs} runs on [0, {horizon:g}], "
                             f"{'with' if disturbance else 'without'} disturbance",
                  dict(case=case, runs=runs, horizon=horizon, disturbance=disturbance, seed=seed))


@app.command()
def run(
    file: Path = typer.Argument(..., metavar="FILE", help="A TOML scenario (see docs/scenarios.md)."),
    fmt: str = typer.Option("table", "--format", "-f", help="table, json, csv or markdown."),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help="For a scenario with a sweep table: a Dask scheduler "
                                            "address, or local:N (default: run here)."),
    trust: bool = typer.Option(False, "--trust", help="Allow a factory system: import the module the file names and "
                                                      "call its function (runs that code; see docs/scenarios.md, "
                                                      "Security)."),
) -> None:
    """Run a TOML scenario: one simulation, or a sweep when the file has a sweep table.

    A case study or a system declared in the file (expressions or matrices) is data and runs as
    is; a factory = "module:function" system imports that module and calls the function, which
    runs its code: only with --trust.
    """
    fmt = _choice(fmt, FORMATS, "--format")
    _scheduler(scheduler)
    from rich.markup import escape

    from ..io.scenario import build_scenario, run_scenario
    from ..io.scenario_schema import load_scenario

    scn = load_scenario(file)
    if scheduler and scn.sweep is None:
        raise _UserError("--scheduler: only for a scenario with a [sweep] table")
    built = build_scenario(scn, trust=trust)
    title = escape(scn.name or file.name)
    if scn.sweep is not None:
        client, cluster = _dask_client(scheduler)
        try:
            with _progress(f"{scn.name or file.name}: sweep", fmt, unit="chunks") as pr:
                res = run_scenario(built, client=client,
                                   progress=pr.chunks(runs_per_step=min(scn.sweep.chunk, scn.sweep.runs)))
        finally:
            if client is not None:
                client.close()
            if cluster is not None:
                cluster.close()
        render.sweep_summary(res, fmt, title, dict(scenario=str(file), name=scn.name, runs=scn.sweep.runs))
        return
    with _progress(f"{scn.name or file.name}: simulating", fmt):
        r = run_scenario(built)
    (sup_name,) = built.supervisors
    head = dict(scenario=str(file), name=scn.name, supervisor=sup_name, status=r.status.value, message=r.message,
                n_switches=int(r.metrics["n_switches"]), t_span=list(built.t_span), engine=scn.run.engine)
    render.run_metrics(r, fmt, title, head, scn.run.engine)


@app.command()
def report(
    target: str = typer.Argument(..., metavar="TARGET", help="lorenz, pendulum, or a TOML scenario file."),
    out: Path = typer.Option(Path("report.html"), "--out", "-o", help="The HTML file to write."),
    quick: bool = typer.Option(False, "--quick", help="Fewer, shorter runs (no ensembles, the quick analysis)."),
    engine: Optional[str] = typer.Option(None, "--engine", help="Case studies: numba or scipy (default: the "
                                                                "reproduction's); a scenario names its own."),
    analysis: bool = typer.Option(True, "--analysis/--no-analysis", help="Add the analysis section (case studies "
                                                                         "and scenarios of a case study)."),
    trust: bool = typer.Option(False, "--trust", help="Allow a scenario's factory system (as `run --trust`)."),
) -> None:
    """Write one self-contained HTML report (tables, figures, analysis verdicts) of a case study or a scenario."""
    from .html_report import TARGETS

    if target.strip().lower() in TARGETS:
        target = target.strip().lower()
    elif not Path(target).is_file():
        raise _UserError(f"TARGET: {target!r} is neither {' nor '.join(TARGETS)} nor a scenario file")
    elif engine is not None:
        raise _UserError("--engine: only for the case studies (a scenario names its engine in [run])")
    if engine is not None:
        engine = _engine(engine)
    if out.exists() and out.is_dir():
        raise _UserError(f"--out: {str(out)!r} is a directory; give the path of an .html file")
    _writable_dir(out.parent if str(out.parent) else Path("."), "--out")
    import time

    from .html_report import write_report

    t0 = time.perf_counter()
    with _progress(f"report {target}") as pr:
        path = write_report(target, out, quick=quick, engine=engine, analysis=analysis, trust=trust,
                            progress=pr.stage)
    size = path.stat().st_size
    sys.stdout.write(f"wrote {path} ({size / 1024:.0f} kB, {time.perf_counter() - t0:.1f} s)\n")


export_app = typer.Typer(no_args_is_help=True, help="Export a scenario's sampled supervisor: C source or an FMU "
                                                     "(docs/deployment.md).")
app.add_typer(export_app, name="export")


def _scenario_supervisor(file: Path, trust: bool):
    """The one sampled supervisor of a scenario, the system's output dimension and its mode names."""
    import numpy as np

    from ..io.scenario import build_scenario
    from ..io.scenario_schema import load_scenario

    built = build_scenario(load_scenario(file), trust=trust)
    if len(built.supervisors) != 1:
        raise _UserError(f"FILE: the scenario has {len(built.supervisors)} supervisors (a sweep); export one at a time")
    (sup,) = built.supervisors.values()
    p = int(np.asarray(built.system.output(np.asarray(built.x0, dtype=float)), dtype=float).size)
    return sup, p, tuple(built.system.modes)


def _export(fn, file: Path, out: Path, name: str, trust: bool):
    from ..errors import ConfigError

    sup, p, modes = _scenario_supervisor(file, trust)
    try:
        return fn(sup, out, name=name, outputs=p, mode_names=modes)
    except ConfigError as exc:
        if exc.field in ("directory", "path"):
            raise _UserError(f"--out: {exc.reason}") from None
        if exc.field == "name":
            raise _UserError(f"--name: {exc.reason}") from None
        if exc.field == "supervisor":
            raise _UserError(f"scenario.supervisor: {exc.reason} (set [supervisor] period = ...)") from None
        raise


_TRUST = "Allow a factory system (as `run --trust`)."


@export_app.command("c")
def export_c_command(
    file: Path = typer.Argument(..., metavar="SCENARIO", help="A TOML scenario with a sampled supervisor."),
    out: Path = typer.Option(..., "--out", "-o", help="The directory to write name.h, name.c and README.md into."),
    name: str = typer.Option("supervisor", "--name", help="The C prefix of the exported names."),
    trust: bool = typer.Option(False, "--trust", help=_TRUST),
) -> None:
    """Write the scenario's sampled supervisor as dependency-free C99 (name.h, name.c, README.md)."""
    from ..export import export_c

    d = _export(export_c, file, out, name, trust)
    sys.stdout.write(f"wrote {d / (name + '.h')}, {d / (name + '.c')}, {d / 'README.md'}\n")


@export_app.command("fmu")
def export_fmu_command(
    file: Path = typer.Argument(..., metavar="SCENARIO", help="A TOML scenario with a sampled supervisor."),
    out: Path = typer.Option(..., "--out", "-o", help="The .fmu file to write."),
    name: str = typer.Option("supervisor", "--name", help="The FMU's model identifier (a C identifier)."),
    trust: bool = typer.Option(False, "--trust", help=_TRUST),
) -> None:
    """Write the scenario's sampled supervisor as an FMI 2.0 co-simulation FMU (sources and this platform's binary)."""
    from ..export import export_fmu

    path = _export(export_fmu, file, out, name, trust)
    sys.stdout.write(f"wrote {path} ({path.stat().st_size / 1024:.0f} kB)\n")


@app.command(context_settings={"allow_extra_args": True, "ignore_unknown_options": True,
                               "help_option_names": []})
def bench(
    ctx: typer.Context,
) -> None:
    """Run the benchmarks; all arguments are passed on to the benchmark runner (try `bench --help`)."""
    B = _optional_module("supervisory.app.bench", "bench")

    args = list(ctx.args)
    quiet = "--quiet" in args or "-h" in args or "--help" in args
    with _argparse_one_line("supervisory bench"), _progress("bench", "json" if quiet else "table",
                                                            capture_stderr=True):
        code = B.main(args)
    raise typer.Exit(int(code or 0))


class _argparse_one_line:
    """While forwarding to an argparse ``main``: its usage errors (``prog`` only) become one-line user errors.

    argparse prints its usage (several lines) and exits with 2; here ``ArgumentParser.error``
    of the parser named ``prog`` raises :class:`_UserError` instead (other parsers are untouched).
    """

    def __init__(self, prog: str):
        self.prog = prog

    def __enter__(self):
        import argparse

        self.cls, self.original = argparse.ArgumentParser, argparse.ArgumentParser.error
        prog, original = self.prog, self.original

        def error(parser, message):
            if parser.prog != prog:
                return original(parser, message)
            raise _UserError(f"{prog}: {message} (see {prog} --help)")

        self.cls.error = error
        return self

    def __exit__(self, *exc):
        self.cls.error = self.original


# ----------------------------------------------------------------------------- entry point


def _split_debug(argv: list[str]) -> tuple[list[str], bool]:
    """Remove ``--debug`` and ``--quiet`` wherever they appear before ``bench`` (whose arguments are forwarded) or ``--``.

    ``--quiet`` sets :data:`_QUIET` (no progress display, no notices on stderr).
    """
    out, debug, forwarding = [], False, False
    _QUIET[0] = False
    for a in argv:
        if not forwarding and a == "--debug":
            debug = True
            continue
        if not forwarding and a == "--quiet":
            _QUIET[0] = True
            continue
        if a in ("bench", "--"):
            forwarding = True
        out.append(a)
    return out, debug


def _is_usage_error(exc: BaseException) -> bool:
    # typer vendors click: recognise its ClickException/UsageError by their interface
    return callable(getattr(exc, "format_message", None)) and isinstance(getattr(exc, "exit_code", None), int)


_CONTROL = re.compile(r"[\x00-\x08\x0b-\x1f\x7f-\x9f]")


def _one_line(msg: Any) -> str:
    """``msg`` on one line, control characters (terminal escapes) shown escaped."""
    text = " ".join(str(msg).split())
    return _CONTROL.sub(lambda m: repr(m.group())[1:-1], text)


def main(argv: List[str] | None = None) -> int:
    """Entry point of the ``supervisory`` command; returns the exit code.

    Parameters
    ----------
    argv
        Arguments (default ``sys.argv[1:]``).
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    argv, debug = _split_debug(argv)
    if not argv:
        argv = ["--help"]
    command = typer.main.get_command(app)
    err = sys.stderr
    from .progress import quiet_notices

    try:
        with quiet_notices(_QUIET[0]):
            rv = command.main(args=argv, prog_name="supervisory", standalone_mode=False)
        if rv == 130:  # typer turns Ctrl-C inside a command into this exit code, silently (no command returns it)
            err.write("error: interrupted\n")
        return int(rv) if isinstance(rv, int) else 0
    except typer.Exit as exc:  # pragma: no cover - returned, not raised, in non-standalone mode
        return int(exc.exit_code)
    except (typer.Abort, KeyboardInterrupt):
        err.write("error: interrupted\n")
        return 130
    except SystemExit as exc:  # a forwarded main (bench) exiting, e.g. after --help
        if exc.code is None or isinstance(exc.code, int):
            return int(exc.code or 0)
        err.write(f"error: {_one_line(exc.code)}\n")
        return 1
    except _UserError as exc:
        if debug:
            traceback.print_exc()
        err.write(f"error: {_one_line(exc)}\n")
        return 2
    except Exception as exc:  # noqa: BLE001 - the CLI never shows a traceback unless --debug
        from ..errors import SupervisoryError

        if debug:
            traceback.print_exc()
        if _is_usage_error(exc):
            err.write(f"error: {_one_line(exc.format_message())}\n")
            return 2
        if isinstance(exc, SupervisoryError):
            err.write(f"error: {_one_line(exc)}\n")
            return 2
        if isinstance(exc, OSError) and exc.filename is not None:  # a path the user gave: missing, a directory...
            err.write(f"error: {_one_line(exc.filename)}: {_one_line(exc.strerror or exc)}\n")
            return 2
        if isinstance(exc, MemoryError):
            err.write(f"error: out of memory: the request is too large for this machine"
                      f"{' (' + _one_line(exc) + ')' if str(exc) else ''}\n")
            return 2
        err.write(f"error: internal error: {type(exc).__name__}: {_one_line(exc)}"
                  + ("" if debug else " (rerun with --debug for the traceback)") + "\n")
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
