"""Turn mutmut's results (``mutants/``) into the plain-text report of ``make mutation``.

Run from the project root after ``mutmut run``::

    python tools/mutation_report.py [--wall SECONDS] [--json PATH] > out/mutation/report.txt

The report has the score per module (mutants, killed, survived, no tests, timeout, other) and
every mutant that no test killed (status "survived" or "no tests") with its source line and
its diff.  ``--json`` also writes the same records as JSON.  Reads mutmut's own files only
(``mutants/**/*.py.meta``); needs mutmut installed (the ``mutation`` extra) for the diffs.

Score = (killed + timeout) / (mutants − skipped − not checked): a mutant that no selected
test reaches ("no tests") counts against the score, like a survivor.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from collections import Counter
from pathlib import Path

from mutmut.mutation.diff_apply import get_diff_for_mutant
from mutmut.stats import status_by_exit_code

MUTANTS = Path("mutants")
UNKILLED = ("survived", "no tests")
COLUMNS = ("killed", "survived", "no tests", "timeout")


def _function_of(key: str) -> str:
    """``supervisory.core.partition.xǁPartitionǁ__init____mutmut_6`` → ``Partition.__init__``."""
    name = key.rpartition("__mutmut_")[0].rpartition(".")[2]
    if name.startswith("xǁ"):
        return ".".join(p for p in name[2:].split("ǁ") if p)
    return name[2:] if name.startswith("x_") else name


def _changed_lines(diff: str) -> tuple[list[str], list[str]]:
    minus = [ln[1:] for ln in diff.splitlines() if ln.startswith("-") and not ln.startswith("---")]
    plus = [ln[1:] for ln in diff.splitlines() if ln.startswith("+") and not ln.startswith("+++")]
    return minus, plus


def collect() -> list[dict]:
    rows = []
    for meta in sorted(MUTANTS.glob("src/**/*.py.meta")):
        path = meta.relative_to(MUTANTS).with_suffix("")  # src/supervisory/x.py
        data = json.loads(meta.read_text(encoding="utf-8"))
        spans = data.get("source_span_by_key", {})
        for key, code in data["exit_code_by_key"].items():
            span = spans.get(key)
            rows.append({
                "key": key,
                "module": str(path),
                "function": _function_of(key),
                "line": span[0] if span else None,
                "status": status_by_exit_code[code],
                "duration": data.get("durations_by_key", {}).get(key),
            })
    return rows


def _number(key: str) -> int:
    return int(key.rpartition("__mutmut_")[2])


def report(rows: list[dict], wall: float | None) -> str:
    out = []
    try:
        rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "src"], capture_output=True,
                               text=True).stdout.strip()
    except OSError:
        rev, dirty = "", ""
    import mutmut

    out.append(f"Mutation testing report: mutmut {mutmut.__version__}, source {rev or '?'}"
               f"{' (src/ has uncommitted changes)' if dirty else ''}")
    if wall is not None:
        out.append(f"Wall time of `mutmut run`: {wall:.0f} s ({wall / 60:.1f} min)")
    out.append("Score = (killed + timeout) / (mutants - skipped - not checked); 'no tests' counts as a survivor.")
    out.append("")
    by_mod: dict[str, Counter] = {}
    for r in rows:
        by_mod.setdefault(r["module"], Counter())[r["status"]] += 1
    head = f"{'module':<36}{'mutants':>8}{'killed':>8}{'survived':>9}{'no tests':>9}{'timeout':>8}{'other':>7}{'score':>8}"
    out.append(head)
    out.append("-" * len(head))
    total = Counter()
    for mod in sorted(by_mod):
        c = by_mod[mod]
        total.update(c)
        out.append(_row(mod, c))
    out.append("-" * len(head))
    out.append(_row("TOTAL", total))
    other = {k: v for k, v in total.items() if k not in COLUMNS}
    if other:
        out.append(f"other: {dict(other)}")
    out.append("")

    unkilled = [r for r in rows if r["status"] in UNKILLED]
    out.append(f"Mutants no test killed: {len(unkilled)}")
    out.append("=" * 80)
    for r in sorted(unkilled, key=lambda r: (r["module"], r["line"] or 0, _number(r["key"]))):
        out.append(f"{r['module']}:{r['line']}  {r['function']}  [{r['status']}]  {r['key']}")
        out.append(r["diff"])
        out.append("")
    return "\n".join(out) + "\n"


def _row(name: str, c: Counter) -> str:
    n = sum(c.values())
    other = n - sum(c[k] for k in COLUMNS)
    denom = n - c["skipped"] - c["not checked"]
    score = f"{100.0 * (c['killed'] + c['timeout']) / denom:.1f}%" if denom else "-"
    return (f"{name:<36}{n:>8}{c['killed']:>8}{c['survived']:>9}{c['no tests']:>9}{c['timeout']:>8}"
            f"{other:>7}{score:>8}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--wall", type=float, default=None, help="wall time of the run in seconds")
    ap.add_argument("--json", type=Path, default=None, help="also write the records as JSON here")
    a = ap.parse_args(argv)
    if not MUTANTS.is_dir():
        print("no mutants/ directory: run `make mutation` (mutmut run) first", file=sys.stderr)
        return 1
    rows = collect()
    for r in rows:
        if r["status"] in UNKILLED:
            diff = get_diff_for_mutant(r["key"], path=r["module"])
            # the hunk header counts lines from the function's start; keep the changed lines only
            minus, plus = _changed_lines(diff)
            r["minus"], r["plus"] = minus, plus
            r["diff"] = "\n".join([*("  - " + m for m in minus), *("  + " + p for p in plus)])
    sys.stdout.write(report(rows, a.wall))
    if a.json is not None:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(json.dumps(rows, indent=1, ensure_ascii=False), encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
