"""The ``supervisory`` command: reproduce (JSON, CSV, markdown, table), analyze, bench, and error handling.

The headline commands run in a subprocess through the installed entry point (as
a user would); formatting details and the forwarding commands are checked in
process through :func:`supervisory.app.cli.main`.
"""

from __future__ import annotations

import csv
import io
import json
import os
import shutil
import subprocess
import sys
import types
from pathlib import Path

import pytest

from supervisory.app import cli, render
from supervisory.cases import lorenz as L
from supervisory.cases import pendulum as Pd

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared" / "reference" / "paper_tables.json"
PAPER = json.loads((SHARED if SHARED.exists() else REPO / "src/supervisory/data/paper_tables.json").read_text())
TABLES = ("table1_no_disturbance", "table2_disturbance_eq9")
CONTROLLERS = ("cancellation", "linear", "no_control", "supervisory")
FUNCTIONALS = ("J_e", "J_a", "J_u")
PNG = b"\x89PNG\r\n\x1a\n"


def _command() -> list[str]:
    exe = Path(sys.executable).with_name("supervisory")
    if exe.exists():
        return [str(exe)]
    found = shutil.which("supervisory")
    return [found] if found else [sys.executable, "-m", "supervisory.app.cli"]


def run(*args: str, cwd: Path | None = None, timeout: float = 600) -> subprocess.CompletedProcess:
    env = {**os.environ, "COLUMNS": "200"}
    return subprocess.run([*_command(), *args], capture_output=True, text=True, cwd=cwd, timeout=timeout, env=env)


# ----------------------------------------------------------------------------- Lorenz, as a user runs it


@pytest.fixture(scope="module")
def lorenz_json(tmp_path_factory):
    out = tmp_path_factory.mktemp("lorenz")
    proc = run("reproduce", "lorenz", "--format", "json", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout), out, proc


def test_lorenz_json_is_one_object_shaped_like_paper_tables(lorenz_json):
    data, _, proc = lorenz_json
    assert isinstance(data, dict)
    for table in TABLES:
        assert set(data[table]) == set(CONTROLLERS)
        for ctrl in CONTROLLERS:
            assert set(data[table][ctrl]) == set(FUNCTIONALS)
            for fn in FUNCTIONALS:
                vals = data[table][ctrl][fn]
                assert isinstance(vals, list) and len(vals) == 2
                assert all(isinstance(v, float) for v in vals)
    assert data["column_order"] == ["ic7", "ic8"]


def test_lorenz_json_compares_with_the_paper(lorenz_json):
    data, _, _ = lorenz_json
    assert data["entry_ratio"] == L.DEFAULT_ENTRY_RATIO
    assert "chi" in data["entry_ratio_note"]
    assert data["chaotic"] == ["no_control"]
    for table in TABLES:
        for ctrl in CONTROLLERS:
            for fn in FUNCTIONALS:
                for i in range(2):
                    paper = PAPER[table][ctrl][fn][i]
                    ours = data[table][ctrl][fn][i]
                    assert data["paper"][table][ctrl][fn][i] == paper
                    dev = data["deviation"][table][ctrl][fn][i]
                    if paper == 0:
                        assert dev is None
                    else:
                        assert dev == pytest.approx((ours - paper) / abs(paper))
                        if ctrl != "no_control":
                            assert abs(dev) <= 0.10, (table, ctrl, fn, i, ours, paper)
                    assert data["sensitive"][table][ctrl][fn][i] is (ctrl == "supervisory")
    assert data["within_10pct"] is True
    assert data["settings"]["engine"] == cli.DEFAULT_ENGINE
    assert data["settings"]["rtol"] == L.RTOL and data["settings"]["atol"] == L.ATOL
    # switching only under the supervisor, and it chatters in Table 1
    assert data["n_switches"]["table1_no_disturbance"]["supervisory"][0] > 100
    assert data["n_switches"]["table2_disturbance_eq9"]["cancellation"] == [0, 0]


def test_lorenz_figures_written(lorenz_json):
    data, out, _ = lorenz_json
    names = {Path(p).name for p in data["figures"]}
    assert {"fig3_cancellation.png", "fig4_supervisory.png"} <= names
    assert {f"error_norm_{t}.png" for t in TABLES} <= names
    assert {f"control_effort_{t}.png" for t in TABLES} <= names
    for p in data["figures"]:
        path = Path(p)
        assert path.parent == out
        assert path.read_bytes()[:8] == PNG and path.stat().st_size > 10_000


def test_lorenz_json_stdout_has_nothing_else(lorenz_json):
    _, _, proc = lorenz_json
    assert proc.stdout.lstrip().startswith("{") and proc.stdout.rstrip().endswith("}")
    assert "Traceback" not in proc.stderr


def test_entry_sweep_json(tmp_path):
    proc = run("reproduce", "lorenz", "--entry-sweep", "--ratios", "0.95,0.99", "--format", "json",
               "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    data = json.loads(proc.stdout)
    rows = data["entry_sweep"]
    assert [r["entry_ratio"] for r in rows] == [0.95, 0.99]
    for r in rows:
        for table in TABLES:
            assert set(r[table]) == set(FUNCTIONALS)
            assert len(r["n_switches"][table]) == 2
    # more switches when the entry band shrinks (χ closer to Δ)
    assert rows[1]["n_switches"]["table1_no_disturbance"][0] > rows[0]["n_switches"]["table1_no_disturbance"][0]
    assert data["paper"]["table1_no_disturbance"]["supervisory"] == PAPER["table1_no_disturbance"]["supervisory"]
    assert data["best_entry_ratio"] in (0.95, 0.99)
    assert (tmp_path / "entry_sweep.png").read_bytes()[:8] == PNG


# ----------------------------------------------------------------------------- pendulum


def test_pendulum_json_and_figures(tmp_path):
    proc = run("reproduce", "pendulum", "--format", "json", "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    data = json.loads(proc.stdout)
    assert set(data["observers"]) == {"slow", "median", "fast", "hybrid"}
    assert data["criteria"]["peak_ok"] and data["criteria"]["settle_ok"]
    assert data["x0"] == list(Pd.X0) and data["e0_norm"] > 5
    assert data["observers"]["hybrid"]["n_switches"] > 0
    assert (tmp_path / "fig2_pendulum.png").read_bytes()[:8] == PNG


@pytest.mark.parametrize("fmt", ["table", "markdown", "csv"])
def test_pendulum_text_formats(fmt, tmp_path, capsys):
    code = cli.main(["reproduce", "pendulum", "--format", fmt, "--no-figures", "--out", str(tmp_path)])
    out = capsys.readouterr().out
    assert code == 0
    assert not any(tmp_path.iterdir())  # --no-figures
    if fmt == "csv":
        rows = list(csv.DictReader(io.StringIO(out)))
        assert [r["observer"] for r in rows] == ["slow", "median", "fast", "hybrid"]
        assert float(rows[3]["peak_e"]) > 5
    else:
        for name in ("slow", "median", "fast", "hybrid"):
            assert name in out
        assert "1.1" in out and "1.3" in out
        if fmt == "markdown":
            assert out.lstrip().startswith("| observer")


# ----------------------------------------------------------------------------- Lorenz formatting (in process)


@pytest.fixture(scope="module")
def small_lorenz():
    from supervisory.paper.reproduce import reproduce_lorenz

    return reproduce_lorenz(tables=("table1_no_disturbance",), controllers=("cancellation", "no_control"),
                            n_samples=201)


def test_lorenz_csv_rows(small_lorenz):
    rows = list(csv.DictReader(io.StringIO(render.lorenz_csv(small_lorenz))))
    assert len(rows) == 2 * 3 * 2
    r = next(r for r in rows if r["controller"] == "cancellation" and r["functional"] == "J_e" and r["ic"] == "ic7")
    assert float(r["paper"]) == PAPER["table1_no_disturbance"]["cancellation"]["J_e"][0]
    assert float(r["deviation"]) == pytest.approx((float(r["ours"]) - float(r["paper"])) / float(r["paper"]))
    assert {r["chaotic"] for r in rows if r["controller"] == "no_control"} == {"True"}


def test_lorenz_markdown_and_table_mark_chaotic_rows(small_lorenz):
    md = render.lorenz_markdown(small_lorenz)
    assert "chaotic" in md and "does not give" in md and "Table 1" in md
    assert f"r = {L.DEFAULT_ENTRY_RATIO:g}" in md
    from rich.console import Console

    con = Console(file=io.StringIO(), width=200)
    render.lorenz_rich(small_lorenz, con)
    text = con.file.getvalue()
    assert "magnitude only" in text and "paper / ours / deviation" in text


def test_lorenz_json_reports_the_ensembles(lorenz_json):
    """Supervisory cells are ensemble medians; the nominal run and the band come with them."""
    data, _, _ = lorenz_json
    ens = data["ensemble"]
    assert ens["n"] == 64 and ens["eps"] == 1e-15
    for table in TABLES:
        assert set(ens[table]) == {"supervisory"}
        for fn in FUNCTIONALS:
            for i in range(2):
                e = ens[table]["supervisory"][fn][i]
                assert e["median"] == data[table]["supervisory"][fn][i]
                assert e["q10"] <= e["median"] <= e["q90"]
                assert e["relative_spread"] >= 0.0
    j_a = ens["table1_no_disturbance"]["supervisory"]["J_a"]
    assert all(e["relative_spread"] > 1e-2 for e in j_a)  # the ill-conditioned cell


# ----------------------------------------------------------------------------- errors


def _one_error_line(proc: subprocess.CompletedProcess) -> str:
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("error: ")
    assert "Traceback" not in proc.stderr
    return lines[0]


@pytest.mark.parametrize("args, needle", [
    (["reproduce", "lorenz", "--entry-ratio", "1.5"], "partition.entry"),
    (["reproduce", "lorenz", "--entry-ratio", "0"], "partition.entry"),
    (["reproduce", "nosuchcase"], "nosuchcase"),
    (["reproduce", "lorenz", "--format", "xml"], "--format"),
    (["reproduce", "lorenz", "--engine", "gpu"], "--engine"),
    (["reproduce", "lorenz", "--rtol", "-1"], "rtol"),
    (["reproduce", "lorenz", "--rtol", "abc"], "--rtol"),
    (["reproduce", "lorenz", "--entry-sweep", "--ratios", "0.5,x"], "--ratios"),
    (["reproduce", "lorenz", "--entry-sweep", "--ratios", "0.9,1.2"], "ratios[1]"),
    (["reproduce", "lorenz", "--no-such-option"], "--no-such-option"),
    (["reproduce"], "CASE"),
    (["nosuchcommand"], "nosuchcommand"),
    (["reproduce", "pendulum", "--entry-sweep"], "lorenz"),
    (["reproduce", "pendulum", "--ensemble", "8"], "lorenz"),
    (["reproduce", "lorenz", "--ensemble", "-1"], "ensemble"),
])
def test_bad_input_one_line_exit_2(args, needle):
    proc = run(*args, timeout=120)
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    line = _one_error_line(proc)
    assert needle in line
    assert proc.stdout == ""


def test_entry_ratio_message_is_the_config_error():
    proc = run("reproduce", "lorenz", "--entry-ratio", "1.5", timeout=120)
    assert _one_error_line(proc) == "error: partition.entry: entry ratio must lie in (0, 1), got 1.5"


@pytest.mark.parametrize("where", ["before", "after"])
def test_debug_shows_traceback(where):
    args = ["reproduce", "lorenz", "--entry-ratio", "1.5"]
    args = ["--debug", *args] if where == "before" else [*args, "--debug"]
    proc = run(*args, timeout=120)
    assert proc.returncode == 2
    assert "Traceback" in proc.stderr and "ConfigError" in proc.stderr
    assert proc.stderr.rstrip().splitlines()[-1].startswith("error: partition.entry")


def test_help_is_fast_and_light():
    proc = run("--help", timeout=60)
    assert proc.returncode == 0
    for word in ("reproduce", "analyze", "bench"):
        assert word in proc.stdout
    code = ("import sys, supervisory.app.cli; "
            "print(sorted(m for m in ('scipy', 'matplotlib', 'numba') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.stdout.strip() == "[]", out.stdout + out.stderr


def test_reproduce_help_lists_options():
    proc = run("reproduce", "--help", timeout=60)
    assert proc.returncode == 0
    for opt in ("--out", "--format", "--entry-ratio", "--entry-sweep", "--engine", "--rtol", "--atol"):
        assert opt in proc.stdout


# ----------------------------------------------------------------------------- analyze and bench forwarding


def test_analyze_calls_analyze_case_and_render(monkeypatch, capsys):
    calls = {}
    fake = types.ModuleType("supervisory.paper.report")

    def analyze_case(case, **options):
        calls["case"] = case
        return {"case": case, "ok": True}

    def render(report, fmt):
        calls["fmt"] = fmt
        return json.dumps(report) if fmt == "json" else f"report for {report['case']}"

    fake.analyze_case, fake.render = analyze_case, render
    monkeypatch.setitem(sys.modules, "supervisory.paper.report", fake)
    assert cli.main(["analyze", "pendulum", "--format", "json"]) == 0
    assert json.loads(capsys.readouterr().out) == {"case": "pendulum", "ok": True}
    assert calls == {"case": "pendulum", "fmt": "json"}
    assert cli.main(["analyze", "lorenz"]) == 0
    assert capsys.readouterr().out.strip() == "report for lorenz"
    assert cli.main(["analyze", "mars"]) == 2
    assert capsys.readouterr().err.count("\n") == 1


def test_analyze_config_error_is_one_line(monkeypatch, capsys):
    from supervisory import ConfigError

    fake = types.ModuleType("supervisory.paper.report")

    def analyze_case(case, **options):
        raise ConfigError("analysis.levels[1]", "bad level")

    fake.analyze_case, fake.render = analyze_case, lambda r, f: ""
    monkeypatch.setitem(sys.modules, "supervisory.paper.report", fake)
    assert cli.main(["analyze", "lorenz"]) == 2
    err = capsys.readouterr().err
    assert err == "error: analysis.levels[1]: bad level\n"


def test_bench_forwards_arguments(monkeypatch):
    seen = {}
    fake = types.ModuleType("supervisory.app.bench")

    def main(argv):
        seen["argv"] = argv
        return 3

    fake.main = main
    monkeypatch.setitem(sys.modules, "supervisory.app.bench", fake)
    assert cli.main(["bench", "--quick", "-n", "5", "lorenz", "--help", "--debug"]) == 3
    assert seen["argv"] == ["--quick", "-n", "5", "lorenz", "--help", "--debug"]
    assert cli.main(["bench"]) == 3
    assert seen["argv"] == []


def test_internal_error_is_one_line_exit_1(monkeypatch, capsys):
    fake = types.ModuleType("supervisory.app.bench")

    def main(argv):
        raise RuntimeError("boom\nsecond line")

    fake.main = main
    monkeypatch.setitem(sys.modules, "supervisory.app.bench", fake)
    assert cli.main(["bench"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "RuntimeError: boom second line" in err and "--debug" in err


# ----------------------------------------------------------------------------- every user mistake: one line, exit 2

SMALL = """
[system]
case = "lorenz"
[supervisor]
kind = "hysteresis"
[run]
t_span = [0.0, 0.2]
engine = "scipy"
[run.options]
n_samples = 11
"""
SMALL_SWEEP = SMALL + """
[sweep]
runs = 2
low = [0.1, 0.0, 0.0, -1.0, -1.0, -1.0]
high = [0.1, 0.0, 0.0, 1.0, 1.0, 1.0]
chunk = 2
"""


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """Scenario files, good and bad, in one directory."""
    d = tmp_path_factory.mktemp("scenarios")
    (d / "ok.toml").write_text(SMALL)
    (d / "sweep.toml").write_text(SMALL_SWEEP)
    (d / "empty.toml").write_text("")
    (d / "binary.toml").write_bytes(b"\x7fELF\x02\x01\x01\x00\x00\x00\xd0\xff" * 64)
    (d / "latin1.toml").write_bytes(b'name = "caf\xe9"\n' + SMALL.encode())
    (d / "invalid.toml").write_text("[system\ncase = 1\n")
    (d / "dup.toml").write_text(SMALL.replace('engine = "scipy"', 'engine = "scipy"\nengine = "numba"'))
    (d / "max_switches.toml").write_text(SMALL + "max_switches = 1e20\n")
    (d / "max_switches_int.toml").write_text(SMALL + "max_switches = 99999999999999999999999\n")
    (d / "unknown.toml").write_text(SMALL + "wobble = 1\n")
    (d / "factory.toml").write_text(
        SMALL.replace('case = "lorenz"', f'factory = "os:system"\n[system.params]\ncommand = "touch {d / "pwned"}"')
        .replace('kind = "hysteresis"', 'kind = "hysteresis"\nlevels = [1.0]\nmodes = ["a", "b"]')
        .replace("[run]", "[run]\nx0 = [1.0]"))
    (d / "deep.toml").write_text("x = " + "[" * 5000 + "]" * 5000 + "\n")
    (d / "huge.toml").write_text("#" + "x" * 2_000_000 + "\n" + SMALL)
    (d / "markup.toml").write_text('name = "[/bold] [link=x"\n' + SMALL)
    (d / "a_dir.toml").mkdir()
    return d


def _one_line_exit_2(code: int, err: str, needle: str) -> None:
    assert code == 2, (code, err)
    assert err.count("\n") == 1 and err.endswith("\n"), err
    assert err.startswith("error: ") and "Traceback" not in err and "usage:" not in err.lower(), err
    assert "internal error" not in err, err
    assert needle in err, (needle, err)


# reported failures of the command line, run as a user runs them
@pytest.mark.parametrize("args, needle", [
    (["run", "/bin/ls"], "binary file"),
    (["run", "{d}/sweep.toml", "--scheduler", "bogus"], "--scheduler"),
    (["run", "{d}/sweep.toml", "--scheduler", "tcp://"], "--scheduler"),
    (["sweep", "lorenz", "--runs", "2", "--scheduler", "bogus"], "--scheduler"),
    (["sweep", "lorenz", "--runs", "2", "--scheduler", "tcp://"], "host and a port"),
    (["run", "{d}/max_switches.toml"], "scenario.run.options.max_switches"),
    (["bench", "--bogus"], "--bogus"),
    (["run", "{d}/factory.toml"], "--trust"),
    (["run", "{d}/a_dir.toml"], "directory"),
])
def test_issue_repros_one_line_exit_2(files, args, needle):
    if args[1] == "/bin/ls" and not Path("/bin/ls").exists():
        args = ["run", str(files / "binary.toml")]
    proc = run(*[a.format(d=files) for a in args], timeout=120)
    _one_line_exit_2(proc.returncode, proc.stderr, needle)
    assert proc.stdout == ""
    assert not (files / "pwned").exists()


@pytest.mark.parametrize("args, needle", [
    # run: files
    (["run", "{d}/missing.toml"], "No such file"),
    (["run", "{d}/a_dir.toml"], "directory"),
    (["run", "{d}"], "directory"),
    (["run", os.devnull], "not a regular file"),
    (["run", "{d}/empty.toml"], "scenario.system"),
    (["run", "{d}/binary.toml"], "binary file"),
    (["run", "{d}/latin1.toml"], "not UTF-8"),
    (["run", "{d}/invalid.toml"], "invalid TOML"),
    (["run", "{d}/dup.toml"], "invalid TOML"),
    (["run", "{d}/deep.toml"], "nested"),
    (["run", "{d}/huge.toml"], "at most"),
    (["run", "{d}/unknown.toml"], "scenario.run.options.wobble"),
    (["run", "{d}/max_switches.toml"], "scenario.run.options.max_switches: must be an integer"),
    (["run", "{d}/max_switches_int.toml"], "scenario.run.options.max_switches: must fit in a 64-bit"),
    (["run", "{d}/factory.toml"], "--trust"),
    (["run", "{d}/factory.toml", "--trust"], "standard library"),
    # run: options
    (["run"], "FILE"),
    (["run", "{d}/ok.toml", "--bogus"], "--bogus"),
    (["run", "{d}/ok.toml", "--format", "xml"], "--format"),
    (["run", "{d}/ok.toml", "--format"], "--format"),
    (["run", "{d}/ok.toml", "extra"], "extra"),
    (["run", "{d}/ok.toml", "--scheduler", "local:1"], "[sweep]"),
    (["run", "{d}/sweep.toml", "--scheduler", "bogus"], "--scheduler"),
    (["run", "{d}/sweep.toml", "--scheduler", "tcp://"], "--scheduler"),
    (["run", "{d}/sweep.toml", "--scheduler", "tcp://host"], "port"),
    (["run", "{d}/sweep.toml", "--scheduler", "tcp://host:99999"], "port"),
    (["run", "{d}/sweep.toml", "--scheduler", "http://host:80"], "--scheduler"),
    (["run", "{d}/sweep.toml", "--scheduler", "local:0"], "local:N"),
    (["run", "{d}/sweep.toml", "--scheduler", "local:100000"], "local:N"),
    (["run", "{d}/sweep.toml", "--scheduler", "local:x"], "local:N"),
    (["run", "{d}/sweep.toml", "--scheduler", ""], "--scheduler"),
    # sweep
    (["sweep"], "CASE"),
    (["sweep", "mars"], "mars"),
    (["sweep", "lorenz", "--runs", "0"], "--runs"),
    (["sweep", "lorenz", "--runs", "abc"], "--runs"),
    (["sweep", "lorenz", "--runs", "99999999999999999999"], "--runs"),
    (["sweep", "lorenz", "--runs"], "--runs"),
    (["sweep", "lorenz", "--seed", "-1"], "--seed"),
    (["sweep", "lorenz", "--chunk", "0"], "--chunk"),
    (["sweep", "lorenz", "--ratios", ","], "--ratios"),
    (["sweep", "lorenz", "--ratios", "x"], "--ratios"),
    (["sweep", "lorenz", "--engine", "gpu"], "--engine"),
    (["sweep", "lorenz", "--format", "xml"], "--format"),
    (["sweep", "lorenz", "--wobble"], "--wobble"),
    (["sweep", "lorenz", "--runs", "2", "--scheduler", "bogus"], "--scheduler"),
    (["sweep", "lorenz", "--runs", "2", "--horizon", "0.1", "--engine", "scipy", "--store", "/dev/null/x"],
     "Not a directory"),
    (["sweep", "lorenz", "--runs", "2", "--horizon", "0.1", "--engine", "scipy", "--store", "{d}"], "store"),
    (["sweep", "lorenz", "--runs", "2", "--horizon", "nan", "--engine", "scipy"], "t_span"),
    # reproduce / analyze / bench / top level
    (["reproduce", "lorenz", "--out", "/dev/null/x"], "--out"),
    (["reproduce", "lorenz", "--ensemble", "99999999999999999999999"], "--ensemble"),
    (["reproduce", "lorenz", "--out"], "--out"),
    (["analyze"], "CASE"),
    (["analyze", "lorenz", "--format", "csv"], "--format"),
    (["analyze", "lorenz", "--wobble"], "--wobble"),
    (["bench", "--bogus"], "--bogus"),
    (["bench", "--repeats", "x"], "--repeats"),
    (["bench", "--repeats"], "--repeats"),
    (["--bogus"], "--bogus"),
    (["nosuchcommand"], "nosuchcommand"),
    (["--debu"], "--debu"),
])
def test_every_mistake_is_one_line_exit_2(files, capsys, args, needle):
    code = cli.main([a.format(d=files) for a in args])
    out, err = capsys.readouterr()
    _one_line_exit_2(code, err, needle)
    assert out == ""
    assert not (files / "pwned").exists()


def test_unreadable_file_is_one_line(files, capsys, monkeypatch):
    target = str(files / "ok.toml")
    real_open = os.open

    def fake_open(path, *a, **k):  # root reads anything: refuse this one file as a non-root user would be
        if os.fspath(path) == target:
            raise PermissionError(13, "Permission denied", target)
        return real_open(path, *a, **k)

    monkeypatch.setattr(os, "open", fake_open)
    _one_line_exit_2(cli.main(["run", target]), capsys.readouterr().err, "Permission denied")


def test_messages_escape_control_characters(capsys):
    code = cli.main(["run", "--form\x1b[2J"])
    err = capsys.readouterr().err
    _one_line_exit_2(code, err, "--form")
    assert "\x1b" not in err and "\\x1b" in err


def test_rich_markup_in_a_name_is_printed_not_interpreted(files, capsys):
    assert cli.main(["run", str(files / "markup.toml")]) == 0
    assert "[/bold] [link=x" in capsys.readouterr().out


def test_bench_help_still_works(capsys):
    assert cli.main(["bench", "--help"]) == 0
    assert "--repeats" in capsys.readouterr().out


def test_bench_argparse_patch_is_scoped(monkeypatch):
    """Only the bench parser's errors are turned into one line, and only while bench runs."""
    import argparse

    original = argparse.ArgumentParser.error
    fake = types.ModuleType("supervisory.app.bench")

    def main(argv):
        other = argparse.ArgumentParser(prog="other")
        with pytest.raises(SystemExit):
            other.parse_args(["--x"])  # another parser: argparse's own behaviour
        p = argparse.ArgumentParser(prog="supervisory bench")
        p.parse_args(argv)
        return 0

    fake.main = main
    monkeypatch.setitem(sys.modules, "supervisory.app.bench", fake)
    assert cli.main(["bench", "--bogus"]) == 2
    assert argparse.ArgumentParser.error is original


def test_bench_first_result_line_reports_cold_new_system_and_warm_against_the_targets():
    from supervisory.app.bench import FIRST_RESULT_TARGETS, first_result_line

    def d(first):  # (the process's exit after its result: 0.25 s more, not part of the time to the result)
        return dict(first_result_s=first, wall_s=first + 0.25, simulate_s=first - 0.3, load_kernel_s=0.1,
                    compile_system_s=0.2)

    line = first_result_line({"cold_cache": d(22.0), "new_system": d(1.2), "warm_cache": d(0.9)})
    assert FIRST_RESULT_TARGETS == {"cold_cache": 20.0, "new_system": 1.5, "warm_cache": 1.0}
    assert "cold cache 22.00 s (target <= 20 s: not met" in line
    assert "new system 1.20 s (target <= 1.5 s: met" in line
    assert "warm cache 0.90 s (target <= 1 s: met" in line and "process with its exit 1.15 s" in line
    # a result file of before the field: the process's wall is the time
    old = first_result_line({"warm_cache": dict(wall_s=1.1, simulate_s=0.6, load_kernel_s=0.1, compile_system_s=0.2)})
    assert "warm cache 1.10 s (target <= 1 s: not met" in old


def test_bench_times_the_first_result_from_the_start_of_the_process(monkeypatch):
    # the time to the first result runs from just before the process is spawned to the stamp the
    # process prints when its result exists (not to its exit)
    import subprocess
    import time

    from supervisory.app import bench

    class Done:
        stdout = "0.5 0.4 2596 0.2 0.05 1000.75"

    clock, perf = iter([1000.0]), iter([5.0, 6.0])  # the process: 1 s from its spawn to its exit
    monkeypatch.setattr(time, "time", lambda: next(clock))
    monkeypatch.setattr(time, "perf_counter", lambda: next(perf))
    monkeypatch.setattr(subprocess, "run", lambda *a, **k: Done)
    r = bench._new_process(None)
    assert r["first_result_s"] == pytest.approx(0.75) and r["wall_s"] == 1.0
    assert r["in_process_s"] == 0.5 and r["n_switches"] == 2596
