"""The package's shape (docs/architecture.md): layers without import cycles, and names that do not shadow.

* ``import supervisory.<module>`` never replaces a function exported from ``supervisory`` (no module
  is named like a function it exports: ``simulate`` lives in ``simulation``, ``sweep`` in
  ``scale.sweeps``); checked in fresh interpreters, since the import state is what matters;
* the modules' top-level imports (not the lazy ones inside functions) form no cycle;
* the store fingerprint of every case factory is the same in two fresh interpreters.
"""

from __future__ import annotations

import ast
import os
import subprocess
import sys

import pytest

import supervisory

PKG_DIR = os.path.dirname(supervisory.__file__)


def _fresh(code: str) -> str:
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return p.stdout.strip()


def test_exported_functions_are_not_shadowed_by_modules():
    out = _fresh(
        "import supervisory as sv\n"
        "sv.SweepResult\n"
        "import supervisory.simulation, supervisory.scale.sweeps, supervisory.scale.batch\n"
        "print(type(sv.sweep).__name__, type(sv.simulate).__name__, type(sv.simulate_batch).__name__)\n")
    assert out == "function function function"
    for name in supervisory.__all__:
        assert not os.path.exists(os.path.join(PKG_DIR, f"{name}.py")), f"module named like export {name!r}"
        assert not os.path.isdir(os.path.join(PKG_DIR, name)), f"package named like export {name!r}"


def _module_name(path: str) -> str:
    rel = os.path.relpath(path, os.path.dirname(PKG_DIR))[:-3].replace(os.sep, ".")
    return rel[: -len(".__init__")] if rel.endswith(".__init__") else rel


def _top_level_imports(path: str, name: str) -> set[str]:
    tree = ast.parse(open(path, encoding="utf-8").read())
    pkg = name if path.endswith("__init__.py") else name.rsplit(".", 1)[0]
    out = set()
    for node in tree.body:  # module level only: imports inside functions are lazy by design
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg.split(".")[: len(pkg.split(".")) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if mod.startswith("supervisory"):
                out.add(mod)
                for a in node.names:  # `from . import x` imports the submodule x
                    out.add(f"{mod}.{a.name}")
        elif isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.startswith("supervisory")}
    return out


def _graph():
    mods = {}
    for dp, _dn, fn in os.walk(PKG_DIR):
        for f in fn:
            if f.endswith(".py"):
                p = os.path.join(dp, f)
                mods[_module_name(p)] = p
    g = {m: {d for d in _top_level_imports(p, m) if d in mods and d != m} for m, p in mods.items()}
    return g


def _cycles(g):
    # Tarjan's strongly connected components; a component of more than one module is a cycle
    index, low, stack, on, comps = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in g[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                comps.append(sorted(comp))

    for v in sorted(g):
        if v not in index:
            visit(v)
    return comps


def test_no_import_cycle_at_module_level():
    cycles = [c for c in _cycles(_graph()) if set(c) - {"supervisory"}]
    # the package's __init__ imports its core; a subpackage importing `supervisory` itself would close a loop
    assert cycles == [], cycles


def test_the_cycle_finder_finds_a_cycle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


@pytest.mark.parametrize("case", ["lorenz", "pendulum"])
def test_case_factory_fingerprint_is_stable_across_processes(case):
    code = (f"from supervisory.cases import {case} as C\n"
            "from supervisory.core.fingerprint import function_fingerprint\n"
            f"print(function_fingerprint(C.{case}_system, 'factory'))\n")
    a, b = _fresh(code), _fresh(code)
    assert a == b and len(a) >= 16


def test_pendulum_sweep_with_params_resumes_in_a_new_process(tmp_path):
    """A store written by ``sweep(pendulum_system, ..., params=...)`` is resumed (not refused) in a new process."""
    store = str(tmp_path / "p.zarr")
    code = (
        "import numpy as np, supervisory as sv\n"
        "from supervisory.cases import pendulum as P\n"
        "X = np.tile(P.X0, (6, 1)); X[:, 2] += np.linspace(-1, 1, 6)\n"
        f"r = sv.sweep(P.pendulum_system, P.pendulum_supervisors(), X, (0.0, 2.0), engine='scipy', chunk=3,\n"
        f"             params={{'amplitude': np.linspace(0.0, 0.05, 6)}}, store={store!r})\n"
        "print(r.chunks_run, r.chunks_skipped, r.info.get('identity'))\n")
    first = _fresh(code).split()
    again = _fresh(code).split()
    assert first[2] == "fingerprint" and int(first[0]) > 0 and first[1] == "0"
    assert again == ["0", first[0], "fingerprint"], (first, again)
