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
from pathlib import Path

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


def _all_imports(path: str, name: str) -> set[str]:
    """Every import of the package in the module, the lazy ones inside functions included."""
    tree = ast.parse(open(path, encoding="utf-8").read())
    return _imports_of([n for n in ast.walk(tree) if isinstance(n, (ast.Import, ast.ImportFrom))], path, name)


def _imports_of(nodes, path: str, name: str) -> set[str]:
    pkg = name if path.endswith("__init__.py") else name.rsplit(".", 1)[0]
    out = set()
    for node in nodes:
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg.split(".")[: len(pkg.split(".")) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if mod.startswith("supervisory"):
                out.add(mod)
                out |= {f"{mod}.{a.name}" for a in node.names}
        elif isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.startswith("supervisory")}
    return out


def _full_graph():
    mods = {}
    for dp, _dn, fn in os.walk(PKG_DIR):
        for f in fn:
            if f.endswith(".py"):
                p = os.path.join(dp, f)
                mods[_module_name(p)] = p
    return {m: {d for d in _all_imports(p, m) if d in mods and d != m} for m, p in mods.items()}


def test_no_import_cycle_even_through_lazy_imports_except_result_and_plotting():
    # SimulationResult.plot imports io.plotting when called, and plotting names the result type:
    # the one circle by design (docs/architecture.md); the lazy imports inside functions close no other
    cycles = [c for c in _cycles(_full_graph()) if set(c) - {"supervisory"}]
    assert cycles in ([], [["supervisory.core.result", "supervisory.io.plotting"]]), cycles


#: The layers, bottom up (docs/architecture.md): a module imports at module level only from its layer or below.
LAYERS = (
    ("supervisory.errors", "supervisory._validate", "supervisory._paths", "supervisory.core", "supervisory.models"),
    ("supervisory.cases", "supervisory.engine", "supervisory.simulation"),
    ("supervisory.scale",),
    ("supervisory.io", "supervisory.paper"),
    ("supervisory.analysis",),
    ("supervisory.export",),
    ("supervisory.app",),
)


def _layer(module: str) -> int | None:
    for k, prefixes in enumerate(LAYERS):
        if any(module == p or module.startswith(p + ".") for p in prefixes):
            return k
    return None  # the package itself


def test_top_level_imports_go_down_the_layers():
    up = sorted((m, d) for m, deps in _graph().items() for d in deps
                if _layer(m) is not None and _layer(d) is not None and _layer(d) > _layer(m))
    assert up == [], up


MAX_LINES = 700
GENERATED = {"engine/numba/dop853.py"}  # written by tools/gen_dop853.py (tests/test_gen_dop853.py)


def test_no_module_over_700_lines():
    """One job per module: every module but the generated DOP853 kernel fits in 700 lines."""
    root = Path(supervisory.__file__).resolve().parent
    long = {str(p.relative_to(root)): n for p in root.rglob("*.py")
            if (n := len(p.read_text(encoding="utf-8").splitlines())) > MAX_LINES}
    assert set(long) <= GENERATED, long
