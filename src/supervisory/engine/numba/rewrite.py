"""Natural numpy code at tuple speed: ``return np.array([a, b, c])`` compiled as ``return (a, b, c)``.

On the numba engine a user function that returns a new array allocates it on every evaluation
(numba's runtime, reference counting, the heap), about 3× the cost of the whole Lorenz step; a
tuple of numbers lives in registers.  Most numpy-style modes build their result as one literal,
``np.array([...])`` (or ``np.asarray``, ``numpy.array``, with ``dtype=float``), so
:func:`tuple_returns` rewrites exactly that shape: every ``return`` of the function must be such a
literal of the same length, with no ``*`` entries.  The rewritten function has the same code
otherwise, the same globals, closure cells and defaults, so it computes the same numbers: the
engine copies each entry into its state either way (docs/engines.md, "Writing modes for the numba
engine").  Anything else is left as written, and :func:`allocation_notice` says once per
function what it costs and how to write it instead.
"""

from __future__ import annotations

import ast
import copy
import dis
import inspect
import textwrap
import types as pytypes
import warnings

import numpy as np

_FLOAT_DTYPES = {"float", "np.float64", "numpy.float64", "np.double", "numpy.double", "float64"}


class AllocationWarning(UserWarning):
    """A user function returns a new array on every evaluation on the numba engine (slow, but correct)."""


def _is_numpy_array_call(node: ast.AST, fn_globals: dict) -> bool:
    """``node`` is ``np.array(<list or tuple literal>)`` (or ``asarray``; at most ``dtype=`` a float type)."""
    if not (isinstance(node, ast.Call) and len(node.args) == 1 and isinstance(node.args[0], (ast.List, ast.Tuple))):
        return False
    f = node.func
    if isinstance(f, ast.Attribute) and isinstance(f.value, ast.Name) and f.attr in ("array", "asarray"):
        if fn_globals.get(f.value.id) is not np:
            return False
    elif isinstance(f, ast.Name):
        if fn_globals.get(f.id) not in (np.array, np.asarray):
            return False
    else:
        return False
    for kw in node.keywords:
        if kw.arg != "dtype" or ast.unparse(kw.value) not in _FLOAT_DTYPES:
            return False
    return not any(isinstance(e, ast.Starred) for e in node.args[0].elts)


class _Returns(ast.NodeVisitor):
    """The ``return`` statements of one function body (not of functions or lambdas nested in it)."""

    def __init__(self):
        self.found: list[ast.Return] = []

    def visit_Return(self, node):
        self.found.append(node)

    def visit_FunctionDef(self, node):  # nested: not ours
        pass

    visit_AsyncFunctionDef = visit_FunctionDef
    visit_Lambda = visit_FunctionDef
    visit_ClassDef = visit_FunctionDef


_JUMPS = frozenset(dis.hasjrel) | frozenset(dis.hasjabs)


def _ops(code) -> list:
    """``code``'s instructions as ``(operation, argument)``, a method call's ``LOAD_METHOD`` read as ``LOAD_ATTR``
    (CPython 3.11 compiles a call of a method of a name the module imported with ``LOAD_ATTR``, else with
    ``LOAD_METHOD``: the same call, which a function compiled apart from its module cannot reproduce)."""
    out = []
    for ins in dis.get_instructions(code):
        if ins.opname in ("RESUME", "CACHE", "EXTENDED_ARG", "NOP"):
            continue
        arg = None if isinstance(ins.argval, pytypes.CodeType) else ins.argval
        if ins.opcode in _JUMPS:
            arg = None  # (a jump's target offset moves with the instructions skipped above)
        out.append(("LOAD_ATTR" if ins.opname == "LOAD_METHOD" else ins.opname, arg))
    return out


def _same_function(compiled, code) -> bool:
    """Whether ``compiled`` (from the source we read) is ``code`` (the running function's): the same
    instructions, constants, names, arguments and free variables.  A source file edited since the function
    was defined reads as another function, and is not rewritten."""
    if compiled is None or sorted(compiled.co_freevars) != sorted(code.co_freevars) or any(
            getattr(compiled, a) != getattr(code, a) for a in (
                "co_names", "co_varnames", "co_argcount", "co_posonlyargcount", "co_kwonlyargcount")):
        return False
    consts = lambda c: tuple(None if isinstance(k, pytypes.CodeType) else k for k in c.co_consts)  # noqa: E731
    return consts(compiled) == consts(code) and _ops(compiled) == _ops(code)


def _arguments(names) -> ast.arguments:
    """Plain positional parameters ``names`` (no defaults: a function object carries its own)."""
    return ast.arguments(posonlyargs=[], args=[ast.arg(arg=a) for a in names], kwonlyargs=[], kw_defaults=[],
                         defaults=[])


def _function_def(name: str, args: ast.arguments, body: list) -> ast.FunctionDef:
    """``def name(args): body`` as an AST node, undecorated, on every Python this package supports."""
    node = ast.FunctionDef(name=name, args=args, body=body, decorator_list=[], returns=None)
    if "type_params" in ast.FunctionDef._fields:  # Python >= 3.12
        node.type_params = []
    return node


def _compiled_inside(fdef: ast.FunctionDef, free, code):
    """The code object of ``fdef`` compiled inside an enclosing function whose arguments are ``free`` (so that
    those names are free variables of it again), at ``code``'s file and first line; ``None`` if it does not compile."""
    outer = _function_def("_supervisory_outer", _arguments(free),
                          [fdef, ast.Return(value=ast.Name(id=fdef.name, ctx=ast.Load()))])
    module = ast.Module(body=[outer], type_ignores=[])
    ast.fix_missing_locations(module)
    ast.increment_lineno(module, code.co_firstlineno - 1)
    try:
        mcode = compile(module, code.co_filename, "exec")
    except (SyntaxError, ValueError, TypeError):
        return None
    outer_code = next(c for c in mcode.co_consts if isinstance(c, pytypes.CodeType))
    return next((c for c in outer_code.co_consts if isinstance(c, pytypes.CodeType) and c.co_name == fdef.name),
                None)


_LAMBDA_NAME = "_supervisory_lambda"


def _lambda_def(fn):
    """A lambda ``lambda args: body`` as the ``ast.FunctionDef`` of ``def _supervisory_lambda(args): return body``,
    or ``None``.

    The body's text is the source span that the positions of this lambda's own instructions cover (Python >=
    3.11: ``co_positions``; two lambdas on one line have different spans); it is accepted only if ``lambda
    args: <that text>``, compiled apart, is this lambda (:func:`_same_function`: its instructions, constants,
    names, arguments and free variables).  Plain positional arguments only (defaults are kept by the function
    object, not the code).
    """
    import linecache

    code = fn.__code__
    if code.co_posonlyargcount or code.co_kwonlyargcount or code.co_flags & (inspect.CO_VARARGS |
                                                                             inspect.CO_VARKEYWORDS):
        return None
    spans = [p for p in code.co_positions() if None not in p and (p[1], p[3]) > (p[0], p[2])]
    if not spans:
        return None
    (l0, c0), (l1, c1) = min((p[0], p[2]) for p in spans), max((p[1], p[3]) for p in spans)
    lines = linecache.getlines(code.co_filename, fn.__globals__)
    if not lines or l1 > len(lines):
        return None
    raw = [ln.encode("utf-8") for ln in lines[l0 - 1:l1]]  # (the columns count UTF-8 bytes)
    if l0 == l1:
        text = raw[0][c0:c1]
    else:
        text = raw[0][c0:] + b"".join(raw[1:-1]) + raw[-1][:c1]
    try:
        body = ast.parse(text.decode("utf-8").strip(), mode="eval").body
    except (SyntaxError, ValueError, UnicodeDecodeError):
        return None
    names = code.co_varnames[:code.co_argcount]
    args = _arguments(names)
    # the check: the text, as a lambda, must be this lambda
    probe = _function_def("_supervisory_probe", args, [ast.Return(value=ast.Lambda(args=args,
                                                                                  body=copy.deepcopy(body)))])
    probe_code = _compiled_inside(probe, code.co_freevars, code)
    twin = None if probe_code is None else next(
        (c for c in probe_code.co_consts if isinstance(c, pytypes.CodeType) and c.co_name == "<lambda>"), None)
    if not _same_function(twin, code):
        return None
    return _function_def(_LAMBDA_NAME, args, [ast.Return(value=body)])


def tuple_returns(fn):
    """``fn`` with every ``return np.array([...])`` turned into ``return (...)``, or ``None`` if not that shape.

    ``fn`` is a plain Python function (a numba dispatcher's ``py_func``).  ``None`` when its source
    is not available, when any ``return`` is not such a literal, when the literals differ in
    length, or when the function is a generator or has nested functions (their closures could not
    be rebuilt exactly).
    """
    if not isinstance(fn, pytypes.FunctionType):
        return None
    code = fn.__code__
    if code.co_flags & (inspect.CO_GENERATOR | inspect.CO_COROUTINE | inspect.CO_ASYNC_GENERATOR):
        return None
    if any(isinstance(c, pytypes.CodeType) for c in code.co_consts):
        return None
    if fn.__name__ == "<lambda>":
        fdef = _lambda_def(fn)
        if fdef is None:
            return None
    else:
        try:
            src = textwrap.dedent(inspect.getsource(fn))
            tree = ast.parse(src)
        except (OSError, TypeError, SyntaxError, IndentationError):
            return None
        if len(tree.body) != 1 or not isinstance(tree.body[0], ast.FunctionDef) or tree.body[0].name != fn.__name__:
            return None  # source that is not this one function
        fdef = tree.body[0]
        fdef.decorator_list = []
        # the source read must be the running function's (a file edited since would give other numbers)
        as_read = _compiled_inside(fdef, code.co_freevars, code)
        tree = ast.parse(src)  # (a fresh tree for the rewrite: compile() leaves the first one annotated)
        fdef = tree.body[0]
        if not _same_function(as_read, code):
            return None
    visitor = _Returns()
    for stmt in fdef.body:
        visitor.visit(stmt)
    rets = visitor.found
    if not rets or not all(r.value is not None and _is_numpy_array_call(r.value, fn.__globals__) for r in rets):
        return None
    if len({len(r.value.args[0].elts) for r in rets}) != 1 or len(rets[0].value.args[0].elts) == 0:
        return None
    for r in rets:
        r.value = ast.Tuple(elts=r.value.args[0].elts, ctx=ast.Load())
    fdef.decorator_list = []
    free = code.co_freevars
    # the free variables become free again inside an enclosing function of the same names
    new_code = _compiled_inside(fdef, free, code)
    if new_code is None:
        return None
    if set(new_code.co_freevars) != set(free):
        return None
    cells = dict(zip(free, fn.__closure__ or ()))
    closure = tuple(cells[v] for v in new_code.co_freevars) or None
    new = pytypes.FunctionType(new_code, fn.__globals__, fn.__name__, fn.__defaults__, closure)
    new.__kwdefaults__ = fn.__kwdefaults__
    new.__qualname__ = fn.__qualname__ + ".as_tuple"  # its own entries in numba's disk cache
    new.__module__ = fn.__module__
    new.__doc__ = fn.__doc__
    return new


_ALLOCATING = {"array", "asarray", "empty", "zeros", "ones", "full", "copy", "concatenate", "stack", "hstack",
               "vstack", "dot", "empty_like", "zeros_like", "ones_like", "full_like", "linspace", "arange"}
_NOTICED: set = set()


def allocates(fn) -> bool:
    """Whether ``fn``'s source builds an array: a call of a numpy constructor, ``@``, or arithmetic on ``x``.

    (A function returning a constant array it does not build costs no allocation: no notice.)
    """
    try:
        tree = ast.parse(textwrap.dedent(inspect.getsource(fn)))
    except (OSError, TypeError, SyntaxError, IndentationError):
        return True
    g = getattr(fn, "__globals__", {})
    args = {a.arg for a in tree.body[0].args.args} if tree.body and isinstance(tree.body[0], ast.FunctionDef) else set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            f = node.func
            if isinstance(f, ast.Attribute) and f.attr in _ALLOCATING:
                return True
            if isinstance(f, ast.Name) and g.get(f.id) is not None and getattr(g[f.id], "__name__", "") in _ALLOCATING:
                return True
        if isinstance(node, ast.BinOp) and (isinstance(node.op, ast.MatMult) or any(
                isinstance(side, ast.Name) and side.id in args for side in (node.left, node.right))):
            return True
    return False


def allocation_notice(field: str, fn) -> None:
    """Warn once per function that ``field`` returns a new array on every evaluation (and how to avoid it)."""
    key = (field, getattr(fn, "__code__", None) or id(fn))
    if key in _NOTICED or not allocates(fn):
        return
    _NOTICED.add(key)
    warnings.warn(
        f"{field} returns a new array on every evaluation: on the numba engine that costs about 3x the run time "
        f"of the same function returning a tuple (Lorenz benchmark, benchmarks/numpy_style.py). Return the "
        f"values as `return (a, b, c)`, or build the result as one literal `return np.array([a, b, c])`, which "
        f"the engine compiles as a tuple (docs/engines.md, 'Writing modes for the numba engine').",
        AllocationWarning, stacklevel=2)
