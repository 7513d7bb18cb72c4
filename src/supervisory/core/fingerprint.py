"""Fingerprints of functions, systems and supervisors: a digest of everything that determines their numbers.

A sweep store (:func:`supervisory.sweep`) records the fingerprint of the system and of the
supervisors it was written with, and refuses to resume with other ones; the numba engine can key
its compile caches on the same digests.  A fingerprint is a SHA-256 hex string that is equal in
every process for the same code and the same values: it never depends on ``id()``, memory
addresses, hash randomisation or the order of a set.  It does depend on the Python version
(whose compiler writes the bytecode): another version gives other fingerprints.

What a function's fingerprint covers
------------------------------------

* its code: the bytecode, the constants (nested code objects, i.e. inner functions, lambdas and
  comprehensions, recursively), the names, the local variable names, the argument counts and the
  flags (not the file name, the line numbers or the function's name);
* its default and keyword-only default values;
* the values in its closure cells;
* the *values* of the globals its code (and its nested code) reads, recursively: a global that
  is a function is fingerprinted in turn (a numba ``CPUDispatcher`` through its ``py_func`` and
  its compile options), so a change anywhere in what the function calls is seen.  A recursive
  function (or mutually recursive ones) is fine: a cycle is recorded as a back-reference.

Values are fingerprinted by content:

* ``None``, bools, ints, floats (exactly: ``float.hex``), complex numbers, strings, bytes;
* tuples, lists and dicts (in their order), sets and frozensets (order independent);
* numpy arrays (dtype, shape and bytes; object arrays element by element) and numpy scalars;
* functions as above, ``functools.partial`` objects, bound methods (the function and ``self``);
* modules, classes, builtin functions, ufuncs and other importable named objects by their
  module and qualified name (a change *inside* a module or a class, e.g. ``mod.K = 2`` read as
  ``mod.K``, is **not** seen);
* enum members by their class and name; frozen dataclasses by their class and their fields
  (recursively), e.g. a :class:`~supervisory.Partition` or a
  :class:`~supervisory.analysis.dwell.DwellTimeFunction`.

Anything else (an open file, a lock, a mutable object of some class, ...) has no stable
fingerprint: :class:`Unfingerprintable` is raised, naming where it was found, e.g.
``system.modes['a'].rhs.__globals__['STATE']``.

The functions here are pure: they only read the objects they are given.
"""

from __future__ import annotations

import hashlib
import sys
import types

import numpy as np

from ..errors import ConfigError

__all__ = [
    "Unfingerprintable",
    "fingerprint",
    "function_fingerprint",
    "system_fingerprint",
    "supervisor_fingerprint",
]


class Unfingerprintable(ConfigError):
    """An object has no stable fingerprint.

    ``field`` names where it was found (e.g. ``"rhs.__globals__['STATE']"``); the message says
    what it is.
    """


def fingerprint(obj, name: str = "value") -> str:
    """The fingerprint (SHA-256 hex digest) of ``obj``, a value or a function (see the module docstring).

    ``name`` is used in the :class:`Unfingerprintable` error to say where an object without a
    stable fingerprint was found.
    """
    return _Walker().digest(obj, name)[0].hex()


def function_fingerprint(fn, name: str | None = None) -> str:
    """The fingerprint of the callable ``fn``: its code, defaults, closure and the globals it reads, recursively.

    Raises
    ------
    ConfigError
        ``fn`` is not callable (``field`` = ``name``).
    Unfingerprintable
        Something ``fn`` depends on has no stable fingerprint.
    """
    label = name if name is not None else getattr(fn, "__qualname__", None) or "function"
    if not callable(fn):
        raise ConfigError(label, f"must be callable, got {type(fn).__name__}")
    return fingerprint(fn, label)


def system_fingerprint(system, name: str = "system") -> str:
    """The fingerprint of a :class:`~supervisory.SwitchedSystem`: what determines its runs.

    Covers the mode names and order, every mode's ``rhs`` and ``control``, the ``output``, the
    ``disturbance``, ``n_state``, ``breakpoints`` (if the system has them) and any other field of
    the system except ``params`` (free-form metadata that the engines do not read).
    """
    import dataclasses

    from .system import SwitchedSystem

    if not isinstance(system, SwitchedSystem):
        raise ConfigError(name, f"must be a SwitchedSystem, got {type(system).__name__}")
    w = _Walker()
    h = hashlib.sha256(b"system\0")
    h.update(w.digest(tuple(system.modes), f"{name}.modes")[0])
    for mname, mode in system.modes.items():
        h.update(w.digest(mode.rhs, f"{name}.modes[{mname!r}].rhs")[0])
        h.update(w.digest(mode.control, f"{name}.modes[{mname!r}].control")[0])
    h.update(w.digest(system.output, f"{name}.output")[0])
    h.update(w.digest(system.disturbance, f"{name}.disturbance")[0])
    h.update(w.digest(int(system.n_state), f"{name}.n_state")[0])
    h.update(w.digest(getattr(system, "breakpoints", None), f"{name}.breakpoints")[0])
    for f in dataclasses.fields(system):  # fields added later are covered too
        if f.name not in ("modes", "output", "disturbance", "n_state", "breakpoints", "params"):
            h.update(f.name.encode() + b"\0")
            h.update(w.digest(getattr(system, f.name), f"{name}.{f.name}")[0])
    return h.hexdigest()


def supervisor_fingerprint(supervisor, name: str = "supervisor") -> str:
    """The fingerprint of a supervisor: its class and its fields.

    For the library's supervisors that is the partition (levels, modes, entry levels), the
    fixed mode's name, and the dwell time: constants by value, a callable ``T(q, s)`` as a
    function (code, closure, globals) or, for a
    :class:`~supervisory.analysis.dwell.DwellTimeFunction`, by its fields.
    """
    from .supervisors import Supervisor

    if not isinstance(supervisor, Supervisor):
        raise ConfigError(name, f"must be a supervisor, got {type(supervisor).__name__}")
    return fingerprint(supervisor, name)


# --------------------------------------------------------------------------------------------- the walk

_NOLOW = sys.maxsize
_GLOBAL_OPS = frozenset(("LOAD_GLOBAL",))
_CODE_FLAGS = 0xFFFF  # the code's own flags (varargs, generator, ...), not the __future__ imports it was compiled with


def _atom(tag: bytes, payload: bytes) -> bytes:
    return hashlib.sha256(tag + b"\0" + len(payload).to_bytes(8, "little") + payload).digest()


def _qualified(obj) -> tuple[str, str] | None:
    """``(module, qualname)`` when importing ``module`` and following ``qualname`` gives ``obj`` back."""
    mod = getattr(obj, "__module__", None)
    qual = getattr(obj, "__qualname__", None) or getattr(obj, "__name__", None)
    if not isinstance(mod, str) or not isinstance(qual, str) or "<" in qual:
        return None
    target = sys.modules.get(mod)
    for part in qual.split("."):
        target = getattr(target, part, None)
        if target is None:
            return None
    return (mod, qual) if target is obj else None


def _global_names(code, out: set) -> set:
    import dis

    for ins in dis.get_instructions(code):
        if ins.opname in _GLOBAL_OPS:
            out.add(ins.argval)
    for c in code.co_consts:
        if isinstance(c, types.CodeType):
            _global_names(c, out)
    return out


def global_names(code) -> set:
    """The names ``code`` (and the code nested in it) loads as globals."""
    return _global_names(code, set())


class _Walker:
    """One fingerprinting pass: a depth-first walk with cycle detection and a memo of finished subtrees.

    ``digest(obj, path)`` returns ``(digest, low)``: the 32-byte digest of ``obj`` and the lowest
    stack position a back-reference inside it points to (``_NOLOW`` if none outside ``obj``).  A
    back-reference is recorded by its distance on the stack, so a subtree's digest does not depend
    on where it is met; subtrees without references outside themselves are memoised.
    """

    def __init__(self):
        self.stack: dict[int, int] = {}  # id -> stack position, of the composites being walked
        self.memo: dict[int, bytes] = {}
        self.keep: list = []  # the memoised objects stay alive, so their ids are not reused

    # -- composites ---------------------------------------------------------------------------
    def _composite(self, obj, tag: bytes, children, unordered: bool = False):
        """Digest of ``tag`` and the ``(label, child, path)`` items of ``children()``.

        ``unordered``: the children's digests are sorted (a set), their labels ignored.
        """
        key = id(obj)
        if key in self.stack:
            pos = self.stack[key]
            return _atom(b"ref", str(len(self.stack) - pos).encode()), pos
        hit = self.memo.get(key)
        if hit is not None:
            return hit, _NOLOW
        pos = len(self.stack)
        self.stack[key] = pos
        low = _NOLOW
        parts = []
        try:
            for label, child, path in children():
                d, lo = self.digest(child, path)
                parts.append(d if unordered else label.encode("utf-8", "surrogatepass") + b"\0" + d)
                low = min(low, lo)
        finally:
            del self.stack[key]
        if unordered:
            parts.sort()
        out = hashlib.sha256(tag + b"\0" + b"".join(parts)).digest()
        if low >= pos:  # no reference to anything outside this subtree: the same digest everywhere
            self.memo[key] = out
            self.keep.append(obj)
            return out, _NOLOW
        return out, low

    # -- dispatch -----------------------------------------------------------------------------
    def digest(self, obj, path: str):
        if obj is None or obj is Ellipsis or obj is NotImplemented:
            return _atom(b"const", repr(obj).encode()), _NOLOW
        if isinstance(obj, np.generic):  # before float/int: np.float64 is a float
            if obj.dtype.hasobject:
                return self._composite(obj, b"npobj", lambda: [("", obj.item(), f"{path}.item()")])
            return _atom(b"npscalar", obj.dtype.str.encode() + b"\0" + obj.tobytes()), _NOLOW
        t = type(obj)
        if t is bool:
            return _atom(b"bool", b"1" if obj else b"0"), _NOLOW
        if t is int:
            return _atom(b"int", str(obj).encode()), _NOLOW
        if t is float:
            return _atom(b"float", obj.hex().encode()), _NOLOW
        if t is complex:
            return _atom(b"complex", f"{obj.real.hex()},{obj.imag.hex()}".encode()), _NOLOW
        if t is str:
            return _atom(b"str", obj.encode("utf-8", "surrogatepass")), _NOLOW
        if t is bytes or t is bytearray:
            return _atom(b"bytes", bytes(obj)), _NOLOW
        if isinstance(obj, np.ndarray):
            return self._array(obj, path)
        if t is tuple or t is list:
            return self._composite(obj, t.__name__.encode(),
                                   lambda: ((str(i), v, f"{path}[{i}]") for i, v in enumerate(obj)))
        if t is dict or t is types.MappingProxyType or _is_ordered_dict(obj):
            return self._composite(obj, b"dict", lambda: _dict_items(obj, path))
        if t is set or t is frozenset:
            return self._set(obj, path)
        if t is types.FunctionType:
            return self._function(obj, path)
        if t is types.CodeType:
            return self._code(obj, path)
        if t is types.ModuleType:
            return _atom(b"module", obj.__name__.encode()), _NOLOW
        if isinstance(obj, type):
            q = _qualified(obj)
            return _atom(b"class", f"{obj.__module__}:{obj.__qualname__}".encode()
                         if q is None else f"{q[0]}:{q[1]}".encode()), _NOLOW
        if t is types.MethodType:
            return self._composite(obj, b"method", lambda: [("func", obj.__func__, f"{path}.__func__"),
                                                            ("self", obj.__self__, f"{path}.__self__")])
        if t is types.BuiltinFunctionType:
            owner = obj.__self__
            if owner is None or isinstance(owner, types.ModuleType):
                return _atom(b"builtin", f"{getattr(obj, '__module__', None)}:{obj.__qualname__}".encode()), _NOLOW
            return self._composite(obj, b"builtin-method", lambda: [("name", obj.__name__, path),
                                                                    ("self", owner, f"{path}.__self__")])
        if t is slice:
            return self._composite(obj, b"slice", lambda: [("start", obj.start, path), ("stop", obj.stop, path),
                                                           ("step", obj.step, path)])
        import functools

        if t is functools.partial:
            return self._composite(obj, b"partial", lambda: [("func", obj.func, f"{path}.func"),
                                                             ("args", obj.args, f"{path}.args"),
                                                             ("keywords", obj.keywords, f"{path}.keywords")])
        py_func = getattr(obj, "py_func", None)
        tmod = getattr(t, "__module__", None) or ""
        if type(py_func) is types.FunctionType and tmod.startswith("numba"):
            return self._composite(obj, b"numba", lambda: [("py_func", py_func, f"{path}.py_func"),
                                                           ("options", _numba_options(obj), f"{path}.targetoptions")])
        if tmod.startswith("numba.core.types"):  # a numba type (in compile options): its name
            return _atom(b"numba-type", str(obj).encode()), _NOLOW
        import enum

        if isinstance(obj, enum.Enum):
            return _atom(b"enum", f"{t.__module__}:{t.__qualname__}.{obj.name}".encode()), _NOLOW
        if isinstance(obj, int):  # another int subclass: its value
            return _atom(b"int", str(int(obj)).encode()), _NOLOW
        if isinstance(obj, float):
            return _atom(b"float", float(obj).hex().encode()), _NOLOW
        import dataclasses

        if dataclasses.is_dataclass(obj) and t.__dataclass_params__.frozen:
            return self._composite(obj, b"dataclass", lambda: _dataclass_items(obj, path))
        if isinstance(obj, np.ufunc):
            return _atom(b"ufunc", obj.__name__.encode()), _NOLOW
        q = _qualified(obj)
        if q is not None:  # an importable named object (a numpy function, a builtin, ...)
            return _atom(b"named", f"{q[0]}:{q[1]}".encode()), _NOLOW
        raise Unfingerprintable(path, f"a {t.__module__}.{t.__qualname__} object has no stable fingerprint (only "
                                      f"numbers, strings, bytes, tuples, lists, dicts, sets, numpy arrays, "
                                      f"functions, modules, classes and frozen dataclasses of these have one)")

    # -- the kinds with structure ----------------------------------------------------------------
    def _array(self, a: np.ndarray, path: str):
        if a.dtype.hasobject:
            return self._composite(a, f"objarray{a.shape}".encode(),
                                   lambda: ((str(i), v, f"{path}.flat[{i}]") for i, v in enumerate(a.flat)))
        dt = a.dtype.str if a.dtype.fields is None else repr(a.dtype.descr)
        return _atom(b"ndarray", f"{dt}|{a.shape}|".encode() + np.ascontiguousarray(a).tobytes()), _NOLOW

    def _set(self, s, path: str):
        # order independent (hash randomisation orders a set of strings differently in every process)
        return self._composite(s, type(s).__name__.encode(), lambda: (("", v, f"{path}{{...}}") for v in s),
                               unordered=True)

    def _code(self, code: types.CodeType, path: str):
        def items():
            yield "ints", (code.co_argcount, code.co_posonlyargcount, code.co_kwonlyargcount, code.co_nlocals,
                           code.co_flags & _CODE_FLAGS), path
            yield "code", code.co_code, path
            yield "consts", code.co_consts, f"{path}.co_consts"
            yield "names", code.co_names, path
            yield "varnames", code.co_varnames, path
            yield "freevars", code.co_freevars, path
            yield "cellvars", code.co_cellvars, path
            yield "exceptiontable", getattr(code, "co_exceptiontable", b""), path

        return self._composite(code, b"code", items)

    def _function(self, fn: types.FunctionType, path: str):
        def items():
            code = fn.__code__
            yield "code", code, f"{path}.__code__"
            yield "defaults", fn.__defaults__, f"{path}.__defaults__"
            yield "kwdefaults", fn.__kwdefaults__, f"{path}.__kwdefaults__"
            for var, cell in zip(code.co_freevars, fn.__closure__ or ()):
                try:
                    value = cell.cell_contents
                except ValueError:  # an empty cell (a name not yet bound)
                    yield f"cell {var}", _EMPTY, path
                else:
                    yield f"cell {var}", value, f"{path}.__closure__[{var!r}]"
            g = fn.__globals__
            b = getattr(fn, "__builtins__", None)
            if isinstance(b, types.ModuleType):
                b = vars(b)
            for gname in sorted(_global_names(code, set())):
                if gname in g:
                    yield f"global {gname}", g[gname], f"{path}.__globals__[{gname!r}]"
                elif b is not None and gname in b:
                    yield f"builtin {gname}", gname, path
                else:
                    yield f"missing {gname}", None, path

        return self._composite(fn, b"function", items)


_EMPTY = ("<empty cell>",)


def _is_ordered_dict(obj) -> bool:
    import collections

    return type(obj) is collections.OrderedDict


def _dict_items(d, path):
    for i, (k, v) in enumerate(d.items()):
        yield f"key {i}", k, f"{path}.keys()[{i}]"
        yield f"value {i}", v, f"{path}[{k!r}]"


def _dataclass_items(obj, path):
    import dataclasses

    t = type(obj)
    yield "class", t, path
    for f in dataclasses.fields(obj):
        yield f.name, getattr(obj, f.name), f"{path}.{f.name}"


def _numba_options(dispatcher) -> dict:
    opts = getattr(dispatcher, "targetoptions", None) or {}
    return {k: opts[k] for k in sorted(opts)}
