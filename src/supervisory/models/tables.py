"""A :class:`~supervisory.SwitchedSystem` from a plain table (the ``[system]`` table of a scenario file).

Pure and safe: the table is data (strings, numbers, lists, tables); expressions go through
:func:`supervisory.models.symbolic.parse_expression` (token whitelist, restricted parser); nothing is
imported or run.  Every mistake is a :class:`~supervisory.ConfigError` naming the key, e.g.
``scenario.system.modes.fast.rhs[1]``.

Symbolic form::

    [system]
    output = ["x1 - z1", "x2 - z2"]
    disturbance = ["0.05*sin(0.3*t)"]       # d1(t); names from [system.disturbances] or d1, d2, ...
    params = {omega = 1.0}
    rhs = ["x2", "-omega**2*sin(x1) + d1", "z2 + u1", "-omega**2*sin(x1) + u2"]   # optional, shared
    [system.states]
    names = ["x1", "x2", "z1", "z2"]
    [system.modes.fast]
    control = ["10*(x1 - z1)", "25*(x1 - z1)"]       # u1, u2 (or [system.inputs] names = [...])
    [system.modes.slow]
    rhs = [...]                                      # a mode's own rhs replaces the shared one

Linear form::

    [system]
    A = [[0.0, 1.0], [-2.0, -0.5]]
    B = [[0.0], [1.0]]
    C = [[1.0, 0.0]]
    E = [[0.0], [1.0]]                 # optional
    disturbance = ["0.1*sin(t)"]       # optional, expressions in t and params
    output = [[1.0, 0.0]]              # optional C_s (default: y = C x; x - z for observers)
    convention = "parallel"            # or "active"
    [system.modes.fast]
    K = [[8.2, 10.3]]                  # u = -K x;  K_y = [[...]]: u = -K y;  L = [[...]]: an observer gain
    [system.modes.pi]
    controller = {A = [[0.0]], B = [[1.0]], C = [[1.0]], D = [[2.0]], input = "error", reference = [1.0]}
    [system.modes.off]                 # an empty table: no control
"""

from __future__ import annotations

from typing import Any, Mapping

from ..core.system import SwitchedSystem
from ..errors import ConfigError

__all__ = ["SYMBOLIC_KEYS", "LINEAR_KEYS", "is_declarative", "system_from_table"]

SYMBOLIC_KEYS = frozenset({"kind", "states", "inputs", "disturbances", "rhs", "output", "disturbance", "params",
                           "modes"})
LINEAR_KEYS = frozenset({"kind", "A", "B", "C", "E", "output", "output_offset", "disturbance", "params",
                         "convention", "modes"})
_LINEAR_MODE_KEYS = frozenset({"K", "K_y", "L", "controller"})
_CONTROLLER_KEYS = frozenset({"A", "B", "C", "D", "input", "reference"})


def is_declarative(table: Mapping[str, Any]) -> bool:
    """Whether a ``[system]`` table is a declarative system (``states`` or ``A``, or ``kind``)."""
    return isinstance(table, Mapping) and ("states" in table or "A" in table
                                           or table.get("kind") in ("symbolic", "linear"))


def _kind(table, field):
    kind = table.get("kind")
    if kind is None:
        if "states" in table and "A" in table:
            raise ConfigError(f"{field}.A", "a system is either symbolic (states) or linear (A), not both")
        kind = "symbolic" if "states" in table else "linear" if "A" in table else None
    if kind not in ("symbolic", "linear"):
        raise ConfigError(f"{field}.kind", f"must be 'symbolic' or 'linear', got {kind!r}")
    return kind


def _names(table, key, field):
    v = table.get(key)
    if v is None:
        return None
    if isinstance(v, Mapping):
        extra = sorted(set(v) - {"names"})
        if extra:
            raise ConfigError(f"{field}.{key}.{extra[0]}", "unknown key; the table has names only")
        if "names" not in v:
            raise ConfigError(f"{field}.{key}.names", "is required")
        v = v["names"]
    if isinstance(v, (str, bytes)) or not isinstance(v, (list, tuple)):
        raise ConfigError(f"{field}.{key}", f"must be a list of names, got {v!r}")
    for i, nm in enumerate(v):
        if not isinstance(nm, str):
            raise ConfigError(f"{field}.{key}[{i}]", f"must be a name (a string), got {nm!r}")
    return list(v)


def _table(v, field, what="a table"):
    if not isinstance(v, Mapping):
        raise ConfigError(field, f"must be {what}, got {type(v).__name__}")
    for k in v:
        if not isinstance(k, str):
            raise ConfigError(field, f"keys must be strings, got {k!r}")
    return v


def _numbers(v, field):
    """Refuse bools and strings anywhere in a (nested) numeric array before numpy sees it."""
    if isinstance(v, bool) or isinstance(v, (str, bytes)) or v is None:
        raise ConfigError(field, f"must be a number, got {v!r}")
    if isinstance(v, (list, tuple)):
        for i, e in enumerate(v):
            _numbers(e, f"{field}[{i}]")
    elif not isinstance(v, (int, float)):
        raise ConfigError(field, f"must be a number, got {type(v).__name__}")
    elif isinstance(v, int) and not -1e308 < v < 1e308:  # (TOML integers have no bound; a double has)
        raise ConfigError(field, "is too large for a double-precision number")
    return v


def _exprs(v, field):
    if isinstance(v, str):
        return [v]
    if not isinstance(v, (list, tuple)) or not v:
        raise ConfigError(field, f"must be a list of expressions (strings), got {v!r}")
    for i, e in enumerate(v):
        if not isinstance(e, str):
            raise ConfigError(f"{field}[{i}]", f"must be an expression (a string), got {e!r}")
    return list(v)


def system_from_table(table: Mapping[str, Any], field: str = "scenario.system") -> SwitchedSystem:
    """Build the :class:`~supervisory.SwitchedSystem` a ``[system]`` table declares (symbolic or linear form).

    Unknown keys are errors.  Nothing in the table is imported or executed: expressions are parsed with
    the whitelist of :mod:`supervisory.models.symbolic`.
    """
    _table(table, field)
    kind = _kind(table, field)
    allowed = SYMBOLIC_KEYS if kind == "symbolic" else LINEAR_KEYS
    for k in table:
        if k not in allowed:
            raise ConfigError(f"{field}.{k}", f"unknown key of a {kind} system; the keys are {sorted(allowed)}")
    params = dict(_table(table.get("params", {}), f"{field}.params"))
    for k, v in params.items():
        _numbers(v, f"{field}.params.{k}")
        if isinstance(v, list):
            raise ConfigError(f"{field}.params.{k}", "must be a number")
    if "modes" not in table:
        raise ConfigError(f"{field}.modes", "is required (a table of modes)")
    modes = _table(table["modes"], f"{field}.modes")
    if not modes:
        raise ConfigError(f"{field}.modes", "must declare at least one mode")
    for name, spec in modes.items():
        _table(spec, f"{field}.modes.{name}")
    if kind == "symbolic":
        from .symbolic import symbolic_family

        states = _names(table, "states", field)
        if states is None:
            raise ConfigError(f"{field}.states", "is required (states.names = [...])")
        if "output" not in table:
            raise ConfigError(f"{field}.output", "is required (expressions of the supervised output)")
        mspecs = {}
        for name, spec in modes.items():
            for k in spec:
                if k not in ("rhs", "control"):
                    raise ConfigError(f"{field}.modes.{name}.{k}", "unknown key; a symbolic mode has rhs and control")
            mspecs[name] = {k: _exprs(v, f"{field}.modes.{name}.{k}") for k, v in spec.items()}
        return symbolic_family(
            states, mspecs, output=_exprs(table["output"], f"{field}.output"),
            rhs=_exprs(table["rhs"], f"{field}.rhs") if "rhs" in table else None,
            inputs=_names(table, "inputs", field), disturbances=_names(table, "disturbances", field),
            disturbance=_exprs(table["disturbance"], f"{field}.disturbance") if "disturbance" in table else None,
            params=params, field=field)

    from .linear import DynamicController, LinearPlant, ObserverGain, OutputFeedback, StateFeedback, linear_family

    for k in ("A", "C"):
        if k not in table:
            raise ConfigError(f"{field}.{k}", "is required for a linear system")
    mats = {k: _numbers(table[k], f"{field}.{k}") for k in ("A", "B", "C", "E") if k in table}
    try:
        plant = LinearPlant(mats["A"], mats.get("B"), mats["C"], mats.get("E"))
    except ConfigError as exc:  # "plant.A" -> "<field>.A"
        raise ConfigError(f"{field}.{exc.field.split('.', 1)[1]}", exc.reason) from None
    mspecs = {}
    for name, spec in modes.items():
        f = f"{field}.modes.{name}"
        for k in spec:
            if k not in _LINEAR_MODE_KEYS:
                raise ConfigError(f"{f}.{k}", f"unknown key; a linear mode has {sorted(_LINEAR_MODE_KEYS)} "
                                              f"(or none: no control)")
        if "L" in spec:
            if "K_y" in spec or "controller" in spec:
                raise ConfigError(f"{f}.L", "an observer gain takes K (u = -K z) only")
            mspecs[name] = ObserverGain(_numbers(spec["L"], f"{f}.L"),
                                        _numbers(spec["K"], f"{f}.K") if "K" in spec else None)
            continue
        given = [k for k in ("K", "K_y", "controller") if k in spec]
        if len(given) > 1:
            raise ConfigError(f"{f}.{given[1]}", f"a mode has one controller; {given[0]} is given already")
        if not given:
            mspecs[name] = None
        elif given[0] == "K":
            mspecs[name] = StateFeedback(_numbers(spec["K"], f"{f}.K"))
        elif given[0] == "K_y":
            mspecs[name] = OutputFeedback(_numbers(spec["K_y"], f"{f}.K_y"))
        else:
            c = _table(spec["controller"], f"{f}.controller")
            for k in c:
                if k not in _CONTROLLER_KEYS:
                    raise ConfigError(f"{f}.controller.{k}", f"unknown key; a controller has {sorted(_CONTROLLER_KEYS)}")
            if "D" not in c:
                raise ConfigError(f"{f}.controller.D", "is required (use [[0.0]] for none)")
            inp = c.get("input", "error")
            if not isinstance(inp, str):
                raise ConfigError(f"{f}.controller.input", f"must be 'error' or 'output', got {inp!r}")
            abcd = tuple(_numbers(c.get(k, []), f"{f}.controller.{k}") for k in ("A", "B", "C", "D"))
            ref = _numbers(c["reference"], f"{f}.controller.reference") if "reference" in c else None
            mspecs[name] = DynamicController(abcd, inp, ref)
    conv = table.get("convention", "parallel")
    if not isinstance(conv, str):
        raise ConfigError(f"{field}.convention", f"must be 'parallel' or 'active', got {conv!r}")
    dist = _exprs(table["disturbance"], f"{field}.disturbance") if "disturbance" in table else None
    out = _numbers(table["output"], f"{field}.output") if "output" in table else None
    off = _numbers(table["output_offset"], f"{field}.output_offset") if "output_offset" in table else None
    try:
        return linear_family(plant, mspecs, output=out, output_offset=off, disturbance=dist, convention=conv,
                             disturbance_params=params, params={})
    except ConfigError as exc:  # name the scenario's key: modes['fast'].K -> <field>.modes.fast.K
        raise ConfigError(f"{field}.{_scenario_key(exc.field, modes)}", exc.reason) from None


def _scenario_key(f: str, modes: Mapping[str, Any]) -> str:
    """The scenario key of a field :func:`linear_family` names (``modes['fast'].system.A`` ->
    ``modes.fast.controller.A``, ``plant.A`` -> ``A``, ``disturbance_params.a`` -> ``params.a``)."""
    for name, spec in modes.items():  # (matched by the mode's own repr: a name may hold quotes or brackets)
        prefix = f"modes[{name!r}]"
        if f == prefix or f.startswith(prefix + ".") or f.startswith(prefix + "["):
            rest = f[len(prefix):]
            if rest.startswith(".system"):
                rest = ".controller" + rest[len(".system"):]
            elif rest.startswith((".input", ".reference")):
                rest = ".controller" + rest
            elif isinstance(spec, Mapping) and "K_y" in spec and (rest == ".K" or rest.startswith((".K[", ".K."))):
                rest = ".K_y" + rest[len(".K"):]
            return f"modes.{name}{rest}"
    if f.startswith("plant."):
        return f.split(".", 1)[1]
    if f == "disturbance_params" or f.startswith("disturbance_params."):
        return "params" + f[len("disturbance_params"):]
    return f
