"""Symbolic modes: expressions over named states, inputs, disturbances and parameters, compiled to the fast form.

Expressions are text (from Python or from a scenario file), so they are parsed as *data*:

1. the text is tokenized and every token is checked against a whitelist **before** anything is parsed:
   names must be declared symbols, ``t``, ``pi`` or one of :data:`FUNCTIONS` (called); numbers must
   be decimal; the only operators are ``+ - * / ** ( ) ,``.  Attribute access (``.``), dunder and
   other underscore names, keywords (``lambda``, ``import``...), strings, subscripts, comparisons
   and anything else are a :class:`~supervisory.ConfigError` naming the key;
2. the checked text is parsed by SymPy's ``parse_expr`` with ``evaluate=False``, the number
   transformation only, and a namespace holding nothing but those symbols and functions (no builtins);
3. parameters are substituted, and constant sub-expressions are folded with bounded float
   arithmetic (so ``9**9**9**9`` is an error, not a hang).

The expressions are then printed as Python source over ``x[i]``, ``d[k]`` and ``t`` (common
sub-expressions shared) returning tuples, and loaded as the mode functions of both engines
(:mod:`._codegen`).  No ``eval`` of user text, no ``sympify`` of raw strings.
"""

from __future__ import annotations

import io
import keyword
import math
import re
import tokenize
from typing import Any, Mapping, Sequence

import numpy as np

from ..core.system import Mode, SwitchedSystem
from ..errors import ConfigError
from ._codegen import function, literal, load, mark_disturbance_reads

__all__ = ["FUNCTIONS", "MAX_EXPRESSION_LENGTH", "check_names", "parse_expression", "parse_expressions",
           "symbolic_family", "disturbance_source"]

MAX_EXPRESSION_LENGTH = 4000
"""The longest expression accepted, in characters."""
MAX_DEPTH = 64
"""The deepest parenthesis nesting accepted."""

#: The functions an expression may call (name in the text → SymPy function; all compile on both engines).
FUNCTIONS = ("sin", "cos", "tan", "asin", "acos", "atan", "atan2", "sinh", "cosh", "tanh", "asinh", "acosh",
             "atanh", "exp", "log", "sqrt", "abs", "sign", "min", "max")
_OPS = {"+", "-", "*", "/", "**", "(", ")", ","}
_NUMBER = re.compile(r"^(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?$")
_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
_INTERNAL = ("Integer", "Float", "Rational", "Add", "Mul", "Pow")
RESERVED = frozenset(FUNCTIONS) | frozenset(_INTERNAL) | {"t", "pi"}
"""Names a symbol may not have."""


def _sympy():
    import sympy

    return sympy


def _function_table():
    sp = _sympy()
    table = {n: getattr(sp, n) for n in FUNCTIONS if n not in ("abs", "min", "max")}
    table.update(abs=sp.Abs, min=_at_least_one(sp.Min), max=_at_least_one(sp.Max), log=_log)
    return table


def _at_least_one(fn):
    """``min``/``max`` of one argument or more (SymPy's ``Min()`` of none is ``oo``, no real number)."""
    def call(*args, **kw):
        if not args:
            raise ValueError(f"{fn.__name__.lower()}() needs at least one argument")
        return fn(*args, **kw)
    return call


def _log(*args, **kw):
    """SymPy's ``log(x)`` and ``log(x, b)``; a constant base must be positive and not 1 (``log(x, 0)`` would
    silently be ``0``: SymPy divides by ``log(0) = zoo``)."""
    sp = _sympy()
    if len(args) == 2 and args[1].is_number:
        b = complex(args[1])
        if b.imag != 0.0 or not b.real > 0.0 or b.real == 1.0:
            raise ValueError(f"log(x, b) needs a base b > 0 and b != 1, got {args[1]}")
    return sp.log(*args, **kw)


def tree_depth(e) -> int:
    """The depth of a SymPy expression tree (iterative: no recursion on a deep one)."""
    best, stack = 0, [(e, 1)]
    while stack:
        node, d = stack.pop()
        if d > best:
            best = d
        stack.extend((a, d + 1) for a in node.args)
    return best


MAX_TREE_DEPTH = 64
"""The deepest expression tree accepted (a power of a power of ... 64 deep); sums and products are flat.
Deeper trees would exhaust the printer's or Python's compiler's nesting limits."""


def _finite_constants(e, field: str, max_depth: int = MAX_TREE_DEPTH):
    """``e`` with its constants in double precision, or a ``ConfigError`` naming ``field``.

    SymPy's exact arithmetic can build constants no double holds (``4294967296**3*x``: an integer beyond
    int64, which numba cannot compile; ``1e308*10*x``: a Float beyond the largest double, printed ``inf``),
    and a division by zero or an empty ``min`` gives ``nan``/``oo``/``zoo``.  Integers beyond 2**53 become
    floats (both engines then run the same double literal); a constant that is not finite is an error.
    """
    sp = _sympy()
    if tree_depth(e) > max_depth:
        raise ConfigError(field, f"is nested deeper than {max_depth} (e.g. a power of a power of ...)")
    for _ in range(8):  # (a replacement can let SymPy combine constants anew: until nothing changes)
        rep = {}
        for a in e.atoms(sp.Number, sp.NumberSymbol) | {v for v in (sp.nan, sp.oo, -sp.oo, sp.zoo) if e.has(v)}:
            if a in (sp.nan, sp.oo, -sp.oo, sp.zoo) or a.is_infinite or a is sp.nan:
                raise ConfigError(field, f"is not finite ({a}): a division by zero, or a constant beyond the "
                                         f"largest double")
            if a.is_Integer:
                if abs(int(a)) > 2 ** 53:
                    try:
                        rep[a] = sp.Float(float(int(a)))
                    except OverflowError:
                        raise ConfigError(field, "has an integer constant beyond the largest double") from None
            elif a.is_Float and not math.isfinite(float(a)):
                raise ConfigError(field, "has a constant beyond the largest double (it would be inf)")
            elif a.is_Float and sp.Float(float(a)) != a:
                rep[a] = sp.Float(float(a))  # (an exact Float with more precision than a double)
        if not rep:
            return e
        e = e.xreplace(rep)
    return e


def check_names(groups: Mapping[str, Sequence[str]], field: str = "") -> dict[str, str]:
    """Validate declared symbol names; returns name → group.

    ``groups``: group (``"states"``, ``"inputs"``, ``"disturbances"``, ``"params"``) → names.  Each name
    must be an identifier starting with a letter, not a reserved name (:data:`RESERVED`, Python keywords),
    and declared once across all groups (a symbol cannot be both a state and a parameter).
    """
    seen: dict[str, str] = {}
    pre = f"{field}." if field else ""
    for group, names in groups.items():
        if isinstance(names, (str, bytes)) or not isinstance(names, (list, tuple)):
            raise ConfigError(f"{pre}{group}", f"must be a list of names, got {names!r}")
        for i, nm in enumerate(names):
            f = f"{pre}{group}.{nm}" if group == "params" and isinstance(nm, str) else f"{pre}{group}[{i}]"
            if not isinstance(nm, str) or not _NAME.match(nm) or keyword.iskeyword(nm):
                raise ConfigError(f, f"must be a name (a letter, then letters, digits or _), got {nm!r}")
            if nm in RESERVED:
                raise ConfigError(f, f"{nm!r} is reserved (t is time; {', '.join(FUNCTIONS)} are functions)")
            if nm in seen:
                raise ConfigError(f, f"{nm!r} is declared twice: as one of the {seen[nm]} and one of the {group}")
            seen[nm] = group
    return seen


def _check_tokens(text, allowed: Mapping[str, Any], field: str, where: str) -> None:
    """Refuse any token outside the whitelist (nothing is parsed or run before this passes)."""
    if not isinstance(text, str):
        raise ConfigError(field, f"must be an expression (a string), got {type(text).__name__}")
    if len(text) > MAX_EXPRESSION_LENGTH:
        raise ConfigError(field, f"is longer than {MAX_EXPRESSION_LENGTH} characters")
    if any(ord(c) < 32 or ord(c) == 127 for c in text):
        raise ConfigError(field, "contains a control character or a line break")
    if not text.strip():
        raise ConfigError(field, "is empty")
    try:
        toks = list(tokenize.generate_tokens(io.StringIO(text).readline))
    except (tokenize.TokenError, SyntaxError, IndentationError) as exc:
        raise ConfigError(field, f"is not a valid expression ({exc})") from None
    toks = [tk for tk in toks if tk.type not in (tokenize.NEWLINE, tokenize.NL, tokenize.ENDMARKER)]
    depth = 0
    for j, tk in enumerate(toks):
        s = tk.string
        nxt = toks[j + 1].string if j + 1 < len(toks) else ""
        if tk.type == tokenize.NAME:
            if s.startswith("__") or s.endswith("__"):
                raise ConfigError(field, f"dunder names ({s!r}) are not allowed in an expression")
            if s == "lambda":
                raise ConfigError(field, "lambdas are not allowed in an expression")
            if keyword.iskeyword(s):
                raise ConfigError(field, f"the keyword {s!r} is not allowed in an expression")
            if s.startswith("_"):
                raise ConfigError(field, f"names starting with '_' ({s!r}) are not allowed in an expression")
            if s in FUNCTIONS:
                if nxt != "(":
                    raise ConfigError(field, f"the function {s!r} must be called, e.g. {s}(x)")
            elif s in allowed:
                if nxt == "(":
                    raise ConfigError(field, f"{s!r} is not a function (the functions are {', '.join(FUNCTIONS)})")
            else:
                raise ConfigError(field, f"unknown symbol {s!r}; {where}: "
                                         f"{', '.join(sorted(allowed)) or 'none'} and the functions "
                                         f"{', '.join(FUNCTIONS)}")
        elif tk.type == tokenize.NUMBER:
            if not _NUMBER.match(s) or len(s) > 40:
                raise ConfigError(field, f"only decimal numbers are allowed, got {s!r}")
            if not math.isfinite(float(s)):
                raise ConfigError(field, f"the number {s} is not finite in double precision")
        elif tk.type == tokenize.OP:
            if s == ".":
                raise ConfigError(field, "attribute access ('.') is not allowed in an expression")
            if s == "^":
                raise ConfigError(field, "'^' is not a power here: write ** (x**2)")
            if s not in _OPS:
                raise ConfigError(field, f"the operator {s!r} is not allowed (only + - * / ** ( ) ,)")
            depth += s == "("
            depth -= s == ")"
            if depth > MAX_DEPTH:
                raise ConfigError(field, f"parentheses nested deeper than {MAX_DEPTH}")
        elif tk.type == tokenize.STRING or tk.type == getattr(tokenize, "FSTRING_START", -1):
            raise ConfigError(field, "strings are not allowed in an expression")
        else:
            raise ConfigError(field, f"the token {s!r} is not allowed in an expression")


def parse_expression(text: str, allowed: Mapping[str, Any], field: str, where: str = "the symbols here are"):
    """One expression as an unevaluated SymPy expression over the symbols ``allowed`` (name → Symbol).

    The token whitelist is checked first (:func:`_check_tokens`); ``ConfigError`` naming ``field`` otherwise.
    ``t`` and ``pi`` must be in ``allowed`` to be usable (``pi`` is always allowed).
    """
    sp = _sympy()
    from sympy.parsing.sympy_parser import auto_number, parse_expr

    allowed = {"pi": sp.pi, **allowed}
    _check_tokens(text, allowed, field, where)
    gd = {"__builtins__": {}, **{k: getattr(sp, k) for k in _INTERNAL}, **_function_table()}
    try:
        expr = parse_expr(text, local_dict=dict(allowed), global_dict=gd, transformations=(auto_number,),
                          evaluate=False)
    except Exception as exc:  # SyntaxError, TypeError (wrong number of arguments)...
        raise ConfigError(field, f"is not a valid expression ({type(exc).__name__}: {str(exc)[:120]})") from None
    if not isinstance(expr, sp.Expr):
        raise ConfigError(field, f"is not a scalar expression (got {type(expr).__name__})")
    return expr


def parse_expressions(mapping: Mapping[str, Any], *, states: Sequence[str] = (), inputs: Sequence[str] = (),
                      disturbances: Sequence[str] = (), params: Mapping[str, float] | Sequence[str] = (),
                      time: bool = True, field: str = "") -> dict[str, tuple]:
    """Parse a mapping key → expression (or list of expressions) safely; returns key → tuple of SymPy expressions.

    The symbols are the declared ``states``, ``inputs``, ``disturbances`` and ``params`` (names, checked by
    :func:`check_names`) and ``t`` when ``time``.  Errors are :class:`ConfigError` naming
    ``<field>.<key>[<index>]``.  Nothing in the text is executed.
    """
    sp = _sympy()
    pnames = list(params) if not isinstance(params, Mapping) else list(params.keys())
    check_names({"states": list(states), "inputs": list(inputs), "disturbances": list(disturbances),
                 "params": pnames}, field)
    allowed = {nm: sp.Symbol(nm, real=True) for nm in [*states, *inputs, *disturbances, *pnames]}
    if time:
        allowed["t"] = sp.Symbol("t", real=True)
    pre = f"{field}." if field else ""
    out = {}
    for key, v in mapping.items():
        if isinstance(v, str):
            out[key] = (parse_expression(v, allowed, f"{pre}{key}"),)
        elif isinstance(v, (list, tuple)):
            out[key] = tuple(parse_expression(e, allowed, f"{pre}{key}[{i}]") for i, e in enumerate(v))
        else:
            raise ConfigError(f"{pre}{key}", f"must be an expression or a list of expressions, got {v!r}")
    return out


# -- constant folding with bounded float arithmetic -------------------------------------------------

_FLOAT_FUNCS = {"sin": math.sin, "cos": math.cos, "tan": math.tan, "asin": math.asin, "acos": math.acos,
                "atan": math.atan, "atan2": math.atan2, "sinh": math.sinh, "cosh": math.cosh, "tanh": math.tanh,
                "asinh": math.asinh, "acosh": math.acosh, "atanh": math.atanh, "exp": math.exp,
                "log": lambda a, b=None: math.log(a) if b is None else math.log(a, b), "sqrt": math.sqrt,
                "Abs": abs, "sign": lambda a: float(np.sign(a)), "Min": min, "Max": max}


def _num(e, field):
    sp = _sympy()
    if e.is_Integer:
        if abs(int(e)) > 2 ** 1000:
            raise ConfigError(field, "a number is too large")
        return float(int(e))
    if e.is_Rational or e.is_Float:
        return float(e)
    if e is sp.pi:
        return math.pi
    args = [_num(a, field) for a in e.args]
    try:
        if e.is_Add:
            v = math.fsum(args)
        elif e.is_Mul:
            v = 1.0
            for a in args:
                v *= a
        elif e.is_Pow:
            v = math.pow(args[0], args[1])
        else:
            fn = _FLOAT_FUNCS.get(type(e).__name__)
            if fn is None:
                raise ConfigError(field, f"unsupported operation {type(e).__name__}")
            v = float(fn(*args))
    except (OverflowError, ValueError, ZeroDivisionError) as exc:
        raise ConfigError(field, f"a constant part cannot be evaluated as a real number ({exc})") from None
    if not math.isfinite(v):
        raise ConfigError(field, "a constant part is not finite")
    return v


def _number(v: float, field: str = "expression"):
    """A folded constant: an Integer when it is an integer of at most 2**53 (so ``x**2.0`` prints ``x**2``)."""
    sp = _sympy()
    if not math.isfinite(v):
        raise ConfigError(field, f"a constant is not finite ({v})")
    if v.is_integer() and abs(v) <= 2 ** 53:
        return sp.Integer(int(v))
    return sp.Float(v)


def _fold(e, field):
    """``e`` with every constant sub-expression replaced by its float value, then evaluated (SymPy's rules)."""
    sp = _sympy()
    if e.is_Atom:
        if e.is_Integer and abs(int(e)) > 2 ** 53:
            return sp.Float(float(int(e)))
        if e.is_Rational and not e.is_Integer:
            return _number(float(e), field)
        if e.is_Float:
            return _number(float(e), field)
        return e
    if not e.free_symbols:
        return _number(_num(e, field), field)
    return e.func(*[_fold(a, field) for a in e.args])


def _substituted(e, values: Mapping, field):
    sp = _sympy()
    return _fold(e.xreplace({sp.Symbol(k, real=True): v for k, v in values.items()}), field)


class _Printer:
    """Python source of SymPy expressions over ``x[i]``, ``d[k]``, ``t`` (math functions, exact float literals)."""

    def __init__(self, names: Mapping[str, str]):
        from sympy.printing.pycode import PythonCodePrinter

        names = dict(names)

        class P(PythonCodePrinter):
            def _print_Symbol(self, e):
                return names.get(e.name, e.name)

            def _print_Float(self, e):
                return literal(float(e))

        self._p = P({"fully_qualified_modules": True})

    def __call__(self, e) -> str:
        return self._p.doprint(e)


def _function_source(name: str, args: str, exprs: Sequence, names: Mapping[str, str]) -> str:
    sp = _sympy()
    pr = _Printer(names)
    temps, reduced = sp.cse(list(exprs), symbols=sp.numbered_symbols("_c"), optimizations=None)
    return function(name, args, [pr(e) for e in reduced], [(str(s), pr(v)) for s, v in temps])


def _param_values(params: Mapping[str, Any], field: str) -> dict:
    sp = _sympy()
    if not isinstance(params, Mapping):
        raise ConfigError(field or "params", f"must be a mapping of names to numbers, got {type(params).__name__}")
    out = {}
    for k, v in params.items():
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
            raise ConfigError(f"{field}.{k}" if field else k, f"must be a number, got {v!r}")
        if isinstance(v, int) and not -1e308 < v < 1e308:
            raise ConfigError(f"{field}.{k}" if field else k, "is too large for a double-precision number")
        if not math.isfinite(float(v)):
            raise ConfigError(f"{field}.{k}" if field else k, f"must be finite, got {v!r}")
        out[k] = sp.Float(float(v))
    return out


def disturbance_source(exprs: Sequence[str], params: Mapping[str, float], field: str = "disturbance") -> str:
    """The generated source of ``disturbance(t)`` from expressions in ``t`` and ``params``."""
    pv = _param_values(params, f"{field}_params")
    parsed = parse_expressions({field: list(exprs)}, params=list(pv), time=True)[field]
    folded = [_finite_constants(_substituted(e, pv, f"{field}[{i}]"), f"{field}[{i}]") for i, e in enumerate(parsed)]
    return _function_source("disturbance", "t", folded, {"t": "t"})


def _as_list(v, field):
    if isinstance(v, str):
        return [v]
    if isinstance(v, (list, tuple)) and v:
        return list(v)
    raise ConfigError(field, f"must be a non-empty list of expressions, got {v!r}")


def symbolic_family(states: Sequence[str], modes: Mapping[str, Any], *, output: Sequence[str],
                    rhs: Sequence[str] | None = None, inputs: Sequence[str] | None = None,
                    disturbances: Sequence[str] | None = None, disturbance: Sequence[str] | None = None,
                    params: Mapping[str, float] | None = None, field: str = "") -> SwitchedSystem:
    """A :class:`~supervisory.SwitchedSystem` from expressions (SymPy), generated in the fast form for both engines.

    Parameters
    ----------
    states
        State names, in order (``x[0]``, ``x[1]``, ...).
    modes
        Mode name → ``{"rhs": [...], "control": [...]}`` (either may be left out: ``rhs`` defaults to the
        system's ``rhs``, no ``control`` means ``u = 0``), or a list of ``rhs`` expressions.
    output
        Expressions of the supervised output ``y`` over the states and parameters.
    rhs
        The plant's right-hand side shared by the modes that give none (over states, inputs,
        disturbances, parameters and ``t``); the inputs are replaced by each mode's ``control``.
        A mode with a ``control`` also keeps its plant ``plant(t, x, u, d)``, the rhs with the
        inputs left as the argument ``u``, for held control (docs/sampled.md); a mode without
        ``control`` has no plant (nothing to hold).
    inputs
        Input names (default ``u1..um``, ``m`` the length of the modes' ``control``).
    disturbances
        Disturbance names (default ``d1..dk``, ``k`` the length of ``disturbance``).
    disturbance
        Expressions of ``d(t)`` over ``t`` and the parameters (``d = 0`` when left out).
    params
        Parameter name → number (substituted as constants).
    field
        Prefix of the field names in errors (e.g. ``"scenario.system"``).
    """
    pre = f"{field}." if field else ""
    if isinstance(states, (str, bytes)) or not isinstance(states, (list, tuple)) or not states:
        raise ConfigError(f"{pre}states", f"must be a non-empty list of state names, got {states!r}")
    if not isinstance(modes, Mapping) or not modes:
        raise ConfigError(f"{pre}modes", "must be a non-empty mapping name -> {rhs, control}")
    if params is not None and not isinstance(params, Mapping):
        raise ConfigError(f"{pre}params", f"must be a mapping name -> number, got {type(params).__name__}")
    params = dict(params or {})
    pv = _param_values(params, f"{pre}params")
    mtables = {}
    m = None
    for name, spec in modes.items():
        f = f"{pre}modes.{name}"
        if not isinstance(name, str) or not name:
            raise ConfigError(f"{pre}modes", f"mode names must be non-empty strings, got {name!r}")
        if isinstance(spec, (list, tuple, str)):
            spec = {"rhs": spec}
        if not isinstance(spec, Mapping):
            raise ConfigError(f, f"must be a table with rhs and/or control, got {spec!r}")
        unknown = sorted(set(spec) - {"rhs", "control"})
        if unknown:
            raise ConfigError(f"{f}.{unknown[0]}", "unknown key; a symbolic mode has rhs and control")
        r = _as_list(spec["rhs"], f"{f}.rhs") if spec.get("rhs") is not None else None
        if r is None and rhs is None:
            raise ConfigError(f"{f}.rhs", "is required (or give the system's rhs)")
        c = _as_list(spec["control"], f"{f}.control") if spec.get("control") is not None else None
        if c is not None:
            if m is not None and len(c) != m:
                raise ConfigError(f"{f}.control", f"has {len(c)} expressions, other modes have {m}")
            m = len(c)
        mtables[name] = (r, c)
    if inputs is not None and (isinstance(inputs, (str, bytes)) or not isinstance(inputs, (list, tuple))):
        raise ConfigError(f"{pre}inputs", f"must be a list of input names, got {inputs!r}")
    if inputs is None:
        inputs = [f"u{j + 1}" for j in range(m or 0)]
    elif m is not None and len(inputs) != m:
        raise ConfigError(f"{pre}inputs", f"declares {len(inputs)} inputs, the modes' control has {m} expressions")
    if disturbance is not None:
        disturbance = _as_list(disturbance, f"{pre}disturbance")
    if disturbances is None:
        disturbances = [f"d{j + 1}" for j in range(len(disturbance or ()))]
    elif disturbance is not None and len(disturbances) != len(disturbance):
        raise ConfigError(f"{pre}disturbance", f"has {len(disturbance)} expressions for {len(disturbances)} "
                                               f"disturbances")
    states, inputs, disturbances = list(states), list(inputs), list(disturbances)
    check_names({"states": states, "inputs": inputs, "disturbances": disturbances, "params": list(pv)}, field)
    sp = _sympy()
    S = {nm: sp.Symbol(nm, real=True) for nm in [*states, *inputs, *disturbances, *pv]}
    T = {"t": sp.Symbol("t", real=True)}

    def scope(*groups, time=True):
        names = {"states": states, "inputs": inputs, "disturbances": disturbances, "params": list(pv)}
        d = {nm: S[nm] for g in groups for nm in names[g]}
        if time:
            d.update(T)
        return d

    n = len(states)
    where_rhs = "the symbols of a right-hand side are the states, inputs, disturbances, params and t"
    rhs_scope = scope("states", "inputs", "disturbances", "params")
    ctrl_scope = scope("states", "params")
    out_scope = scope("states", "params", time=False)

    def parse_list(texts, sc, f, where, length=None):
        if length is not None and len(texts) != length:
            raise ConfigError(f, f"must have {length} expressions, got {len(texts)}")
        return [_finite_constants(_substituted(parse_expression(e, sc, f"{f}[{i}]", where), pv, f"{f}[{i}]"),
                                  f"{f}[{i}]") for i, e in enumerate(texts)]

    shared = parse_list(_as_list(rhs, f"{pre}rhs"), rhs_scope, f"{pre}rhs", where_rhs, n) if rhs is not None \
        else None
    y = parse_list(_as_list(output, f"{pre}output"), out_scope, f"{pre}output",
                   "the symbols of the output are the states and params (no t: output(x))")
    names = {nm: f"x[{i}]" for i, nm in enumerate(states)}
    names.update({nm: f"d[{k}]" for k, nm in enumerate(disturbances)})
    names["t"] = "t"
    src = [_function_source("output", "x", y, names)]
    if disturbances:
        if disturbance is None:
            src.append(function("disturbance", "t", ["0.0"] * len(disturbances)))
        else:
            d_exprs = parse_list(disturbance, scope("params"), f"{pre}disturbance",
                                 "the symbols of the disturbance are the params and t")
            src.append(_function_source("disturbance", "t", d_exprs, names))
    has_ctrl = {}
    # held control (docs/sampled.md): a mode's plant is its rhs with the inputs left as the argument u
    pnames = {**names, **{nm: f"u[{j}]" for j, nm in enumerate(inputs)}}
    plant_of: dict[str, str] = {}
    bodies: dict[str, str] = {}
    for idx, (name, (r, c)) in enumerate(mtables.items()):
        f = f"{pre}modes.{name}"
        rr = parse_list(r, rhs_scope, f"{f}.rhs", where_rhs, n) if r is not None else shared
        cc = parse_list(c, ctrl_scope, f"{f}.control",
                        "the symbols of a control are the states, params and t (control(t, x) sees no d)") \
            if c is not None else None
        if cc is not None:
            # (a mode without control has nothing to hold and no plant: it runs its own rhs)
            body = _function_source("plant", "t, x, u, d", rr, pnames)
            if body not in bodies:
                bodies[body] = f"plant_{idx}"
                src.append(body.replace("def plant(", f"def plant_{idx}(", 1))
            plant_of[name] = bodies[body]
        sub = {S[u]: (cc[j] if cc is not None else sp.Integer(0)) for j, u in enumerate(inputs)}
        # (the control substituted for the inputs: constants may combine anew, and the tree grows)
        rr = [_finite_constants(e.xreplace(sub), f"{f}.rhs[{i}]" if r is not None else f"{pre}rhs[{i}]",
                                2 * MAX_TREE_DEPTH) if sub else e for i, e in enumerate(rr)]
        src.append(_function_source(f"rhs_{idx}", "t, x, d", rr, names))
        if cc is not None:
            src.append(_function_source(f"ctrl_{idx}", "t, x", cc, names))
        has_ctrl[name] = cc is not None
    mod = load("\n".join(src))
    mark_disturbance_reads(mod, len(disturbances))  # (the declared disturbances d[0..k-1])
    fmodes = {name: Mode(getattr(mod, f"rhs_{idx}"), getattr(mod, f"ctrl_{idx}", None), name,
                         plant=getattr(mod, plant_of[name]) if name in plant_of else None)
              for idx, name in enumerate(mtables)}
    model = {"kind": "symbolic", "states": tuple(states), "inputs": tuple(inputs),
             "disturbances": tuple(disturbances), "source": mod.__file__}
    return SwitchedSystem(fmodes, mod.output, n, getattr(mod, "disturbance", None),
                          params={**params, "model": model})
