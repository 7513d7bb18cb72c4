"""Linear modes from matrices and python-control systems, generated in the engines' fast form.

A plant ``x' = A x + B u + E d``, ``y = C x`` (numpy arrays, a ``control.StateSpace`` or
``control.TransferFunction``; or a ``control.NonlinearIOSystem``) and per mode a controller:

* :class:`StateFeedback` ``u = -K x`` (a bare matrix means this: the ``control.lqr`` convention);
* :class:`OutputFeedback` ``u = -K y``;
* :class:`DynamicController` an LTI controller ``xc' = Ac xc + Bc e``, ``u = Cc xc + Dc e``
  driven by the error ``e = r - y`` (default; python-control's ``feedback(P*K)``) or by the output
  (``u = -(Cc xc + Dc y)``, ``feedback(P, K)``; the two agree for ``r = 0``).  A bare
  ``control.StateSpace``/``TransferFunction`` means this, driven by the error;
* :class:`ObserverGain` an observer ``z' = A z + B u + L (y - C z)`` (the pendulum's shape), with
  ``u = -K z`` when a ``K`` is given;
* ``None``: no control (``u = 0``).

:func:`linear_family` builds one :class:`~supervisory.SwitchedSystem` of all modes; dynamic
controllers' states are part of the shared state (after the plant's, in the order of the modes).

Every mode with a control also keeps its plant ``plant(t, X, w, d)`` for a sampled supervisor's
held control (docs/sampled.md): ``w`` is the mode's reported control, sampled and held, and
everything else keeps running.  For a static gain and a dynamic controller ``w = u`` drives the
plant (``x' = A x + B w + E d``) while the controllers' states keep evolving continuously on the
measured output or error (by the convention); for an observer gain without ``K`` ``w`` is the
output injection ``L (y - C z)`` (``z' = A z + w``: a digital observer's correction), with ``K``
it is ``u = -K z`` (the observer runs continuously on the measured output, like a dynamic
controller's state).  Modes without control have no plant.

Every function is generated as Python source with literal coefficients returning tuples
(:mod:`._codegen`), so the family runs on both engines, at full speed on the numba one, without a
line of numba from the user.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from ..core.system import CALLS_USER, ZERO_DISTURBANCE, Mode, SwitchedSystem
from ..errors import ConfigError
from ._codegen import affine, function, load, mark_affine, mark_disturbance_reads, tuple_expr
from ._checks import continuous, is_control_system, matrix, state_space, vector

__all__ = [
    "LinearPlant",
    "NonlinearPlant",
    "StateFeedback",
    "OutputFeedback",
    "DynamicController",
    "ObserverGain",
    "CONVENTIONS",
    "as_plant",
    "linear_family",
]

CONVENTIONS = ("parallel", "active")
"""Multi-controller conventions: ``"parallel"`` (every dynamic controller runs on the measured output at all
times, only the active one drives the plant: bumpless) or ``"active"`` (only the active controller's state
evolves; the others hold their state until they are active again)."""


@dataclass(frozen=True)
class LinearPlant:
    """``x' = A x + B u + E d``, ``y = C x`` (``E`` optional: no disturbance input)."""

    A: Any
    B: Any
    C: Any
    E: Any = None

    def __post_init__(self):
        A = matrix(self.A, "plant.A")
        n = A.shape[0]
        if A.shape != (n, n):
            raise ConfigError("plant.A", f"must be square (n, n), got {A.shape}")
        B = matrix(self.B, "plant.B", (n, None), what="(states, inputs)") if self.B is not None else np.zeros((n, 0))
        C = matrix(self.C, "plant.C", (None, n), what="(outputs, states)")
        E = matrix(self.E, "plant.E", (n, None), what="(states, disturbances)") if self.E is not None \
            else np.zeros((n, 0))
        for k, v in (("A", A), ("B", B), ("C", C), ("E", E)):
            object.__setattr__(self, k, v)

    @property
    def n(self) -> int:
        return self.A.shape[0]

    @property
    def m(self) -> int:
        return self.B.shape[1]

    @property
    def p(self) -> int:
        return self.C.shape[0]

    @property
    def k(self) -> int:
        return self.E.shape[1]

    @classmethod
    def from_control(cls, sys_, disturbance_inputs: Sequence[int] = (), field: str = "plant") -> "LinearPlant":
        """From a continuous ``control.StateSpace``/``TransferFunction`` (``D`` must be zero).

        ``disturbance_inputs``: indices of the inputs that are disturbances ``d`` (their columns of
        ``B`` become ``E``); the others are the control inputs ``u``, in order.
        """
        A, B, C, D = state_space(sys_, field)
        if D.size and np.any(D != 0):
            raise ConfigError(f"{field}.D", "must be zero (a strictly proper plant: y = C x); the feedthrough "
                                            "would make an algebraic loop with output feedback")
        if isinstance(disturbance_inputs, (str, bytes)) or not hasattr(disturbance_inputs, "__iter__"):
            raise ConfigError("disturbance_inputs", f"must be a sequence of input indices, got {disturbance_inputs!r}")
        idx = []
        for j, v in enumerate(disturbance_inputs):
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not 0 <= v < B.shape[1]:
                raise ConfigError(f"disturbance_inputs[{j}]", f"must be an input index in [0, {B.shape[1]}), "
                                                              f"got {v!r}")
            idx.append(int(v))
        ctl = [j for j in range(B.shape[1]) if j not in idx]
        return cls(A, B[:, ctl], C, B[:, idx] if idx else None)


@dataclass(frozen=True)
class NonlinearPlant:
    """A ``control.NonlinearIOSystem`` plant ``x' = updfcn(t, x, u, params) + E d``, ``y = outfcn(t, x, 0, params)``.

    ``params`` reaches the functions as the system's parameter dict, or ``None`` when it has none (so that
    numba can compile a function that does not use it).  The output must not depend on ``u``.
    """

    system: Any
    E: Any = None

    def __post_init__(self):
        s = self.system
        continuous(s, "plant")
        if s.nstates is None or s.nstates < 1:
            raise ConfigError("plant", "a NonlinearIOSystem plant needs states")
        E = matrix(self.E, "plant.E", (s.nstates, None)) if self.E is not None else np.zeros((s.nstates, 0))
        object.__setattr__(self, "E", E)

    n = property(lambda self: int(self.system.nstates))
    m = property(lambda self: int(self.system.ninputs))
    p = property(lambda self: int(self.system.noutputs) if self.system.outfcn is not None else self.n)
    k = property(lambda self: self.E.shape[1])


@dataclass(frozen=True)
class StateFeedback:
    """``u = -K x`` (``K``: inputs × plant states; the ``control.lqr``/``control.place`` convention)."""

    K: Any


@dataclass(frozen=True)
class OutputFeedback:
    """``u = -K y`` (``K``: inputs × outputs)."""

    K: Any


@dataclass(frozen=True)
class DynamicController:
    """An LTI controller: a ``control.StateSpace``/``TransferFunction`` or ``(Ac, Bc, Cc, Dc)``.

    ``input="error"``: ``e = r - y``, ``u = Cc xc + Dc e`` (``reference`` ``r``, default 0);
    ``input="output"``: ``u = -(Cc xc + Dc y)``.  Its state starts at ``x0``'s entries of its block.
    Under held control only ``u`` is sampled and held; ``xc`` keeps evolving on the measured ``e``.
    """

    system: Any
    input: str = "error"
    reference: Any = None


@dataclass(frozen=True)
class ObserverGain:
    """An observer ``z' = A z + B u + L (y - C z)``; ``u = -K z`` if ``K`` is given, else ``u = 0``.

    A family of observer gains has the state ``(x, z)``; its supervised output defaults to the estimation
    error ``x - z``; a mode's reported control is ``u`` (with ``K``) or the output injection ``L (y - C z)``.
    That reported control is what a sampled supervisor holds with ``hold_control=True``.
    """

    L: Any
    K: Any = None


def as_plant(plant, E=None, field: str = "plant"):
    """A :class:`LinearPlant` or :class:`NonlinearPlant` from arrays ``(A, B, C[, E])``, a dict, or python-control."""
    if isinstance(plant, (LinearPlant, NonlinearPlant)):
        if E is not None:
            return type(plant)(*(
                (plant.A, plant.B, plant.C, E) if isinstance(plant, LinearPlant) else (plant.system, E)))
        return plant
    if is_control_system(plant):
        import control as ct

        if isinstance(plant, (ct.StateSpace, ct.TransferFunction)):  # (a StateSpace is a NonlinearIOSystem too)
            p = LinearPlant.from_control(plant, field=field)
            return LinearPlant(p.A, p.B, p.C, E) if E is not None else p
        if isinstance(plant, ct.NonlinearIOSystem):
            return NonlinearPlant(plant, E)
    if isinstance(plant, Mapping):
        unknown = sorted(set(plant) - {"A", "B", "C", "E"})
        if unknown:
            raise ConfigError(f"{field}.{unknown[0]}", "unknown key; a linear plant has A, B, C and E")
        for k in ("A", "C"):
            if k not in plant:
                raise ConfigError(f"{field}.{k}", "is required")
        return LinearPlant(plant["A"], plant.get("B"), plant["C"], plant.get("E", E))
    if isinstance(plant, (tuple, list)) and len(plant) in (3, 4):
        return LinearPlant(*plant) if E is None or len(plant) == 4 else LinearPlant(*plant, E)
    raise ConfigError(field, f"must be a LinearPlant, (A, B, C[, E]), a control.StateSpace, TransferFunction or "
                             f"NonlinearIOSystem, got {type(plant).__name__}")


def _spec(value, name):
    if value is None or isinstance(value, (StateFeedback, OutputFeedback, DynamicController, ObserverGain)):
        return value
    if is_control_system(value):
        return DynamicController(value)
    if isinstance(value, (np.ndarray, list, tuple)) or isinstance(value, (int, float)) and not isinstance(value, bool):
        return StateFeedback(value)
    raise ConfigError(f"modes[{name!r}]", f"must be a StateFeedback, OutputFeedback, DynamicController, "
                                          f"ObserverGain, a gain matrix K (u = -K x), a control system or None, "
                                          f"got {type(value).__name__}")


def _controller_ss(ctrl: DynamicController, where: str, p: int, m: int):
    sysv = ctrl.system
    field = f"{where}.system"
    if is_control_system(sysv):
        Ac, Bc, Cc, Dc = state_space(sysv, field)
    elif isinstance(sysv, (tuple, list)) and len(sysv) == 4:
        Ac = matrix(sysv[0], f"{field}.A")  # (a ragged or huge entry: a ConfigError here)
        if Ac.size == 0:  # no controller states: a static controller u = D e, so no B and no C either
            Ac = np.zeros((0, 0))
            for k, nm in ((1, "B"), (2, "C")):
                if matrix(sysv[k], f"{field}.{nm}").size:
                    raise ConfigError(f"{field}.{nm}", "is given, but the controller has no states (A is empty): "
                                                       "a static controller is D alone; give A for a dynamic one")
        nc = Ac.shape[0]
        if Ac.shape != (nc, nc):
            raise ConfigError(f"{field}.A", f"must be square, got {Ac.shape}")
        Bc = matrix(sysv[1], f"{field}.B", (nc, p), what="(controller states, plant outputs)") if nc \
            else np.zeros((0, p))
        Cc = matrix(sysv[2], f"{field}.C", (m, nc), what="(plant inputs, controller states)") if nc \
            else np.zeros((m, 0))
        Dc = matrix(sysv[3], f"{field}.D", (m, p), what="(plant inputs, plant outputs)")
    else:
        raise ConfigError(field, f"must be a control.StateSpace, TransferFunction or (A, B, C, D), got "
                                 f"{type(sysv).__name__}")
    nc = Ac.shape[0]
    if Bc.shape != (nc, p) or Dc.shape[1] != p:
        raise ConfigError(field, f"has {Bc.shape[1] if nc else Dc.shape[1]} inputs, the plant has {p} outputs "
                                 f"(the controller must take y, shape (controller states, {p}))")
    if Dc.shape[0] != m:
        raise ConfigError(field, f"has {Dc.shape[0]} outputs, the plant has {m} inputs")
    if ctrl.input not in ("error", "output"):
        raise ConfigError(f"{where}.input", f"must be 'error' or 'output', got {ctrl.input!r}")
    r = np.zeros(p) if ctrl.reference is None else vector(ctrl.reference, f"{where}.reference", p)
    if ctrl.input == "output" and ctrl.reference is not None:
        raise ConfigError(f"{where}.reference", "needs input='error' (e = r - y)")
    return Ac, Bc, Cc, Dc, r


def linear_family(plant, modes: Mapping[str, Any], *, output=None, output_offset=None, disturbance=None,
                  E=None, convention: str = "parallel", params: Mapping[str, object] | None = None,
                  disturbance_params: Mapping[str, float] | None = None) -> SwitchedSystem:
    """One :class:`~supervisory.SwitchedSystem` of a plant under a family of controllers (or observer gains).

    Parameters
    ----------
    plant
        :class:`LinearPlant`, ``(A, B, C[, E])``, ``{"A": ..., ...}``, ``control.StateSpace``,
        ``control.TransferFunction`` or ``control.NonlinearIOSystem``.
    modes
        Mode name → :class:`StateFeedback` (or a bare gain ``K``), :class:`OutputFeedback`,
        :class:`DynamicController` (or a bare python-control system), :class:`ObserverGain` or ``None``.
        Observer gains cannot be mixed with controllers.
    output
        The supervised output ``y_s = C_s X`` (a matrix over the plant state or over the whole state);
        default: the plant output ``y`` (the estimation error ``x - z`` for an observer family).
    output_offset
        ``r_s`` with ``y_s = C_s X - r_s`` (e.g. the reference, so that the supervisor watches the error).
    disturbance
        ``d(t)``: a callable (numba-compilable for the numba engine) or a list of expressions in ``t``
        (parsed safely by :func:`supervisory.models.symbolic.parse_expressions`); ``d = 0`` by default.
    E
        The disturbance input matrix (overrides the plant's).
    convention
        ``"parallel"`` or ``"active"`` (:data:`CONVENTIONS`).
    params
        Metadata stored in the system's ``params`` (next to the generated layout).
    disturbance_params
        Named numbers usable in the disturbance expressions.

    Returns
    -------
    SwitchedSystem
        Its ``params["model"]`` holds the layout (``"blocks"``: name → ``(start, stop)`` of the state),
        the convention and, for a linear plant, each mode's closed loop ``X' = A_cl X + c + E_cl d``,
        ``u = U X + u0`` and (a mode with control) its held plant ``"held": {"A", "c", "B"}``,
        ``X' = A X + c + B w + E_cl d`` with the held ``w``.
    """
    P = as_plant(plant, E)
    if not isinstance(modes, Mapping) or not modes:
        raise ConfigError("modes", "must be a non-empty mapping name -> controller")
    if params is not None and not isinstance(params, Mapping):
        raise ConfigError("params", f"must be a mapping (metadata kept in the system's params), got "
                                    f"{type(params).__name__}")
    if convention not in CONVENTIONS:
        raise ConfigError("convention", f"must be one of {CONVENTIONS}, got {convention!r}")
    specs = {}
    for name, v in modes.items():
        if not isinstance(name, str) or not name:
            raise ConfigError("modes", f"mode names must be non-empty strings, got {name!r}")
        specs[name] = _spec(v, name)
    observers = [k for k, v in specs.items() if isinstance(v, ObserverGain)]
    if observers and len(observers) != len(specs):
        other = next(k for k in specs if k not in observers)
        raise ConfigError(f"modes[{other!r}]", "an observer family (ObserverGain modes) cannot mix in controllers")
    n, m, p, k = P.n, P.m, P.p, P.k
    C = P.C if isinstance(P, LinearPlant) else None

    # the state layout: the plant, then each dynamic controller (or the observer's estimate)
    blocks = {"plant": (0, n)}
    N = n
    ctrl = {}
    for name, s in specs.items():
        f = f"modes[{name!r}]"
        if isinstance(s, StateFeedback):
            ctrl[name] = ("sf", matrix(s.K, f"{f}.K", (m, n), what="(inputs, states)"))
        elif isinstance(s, OutputFeedback):
            ctrl[name] = ("of", matrix(s.K, f"{f}.K", (m, p), what="(inputs, outputs)"))
        elif isinstance(s, DynamicController):
            Ac, Bc, Cc, Dc, r = _controller_ss(s, f, p, m)
            nc = Ac.shape[0]
            blocks[f"controller:{name}"] = (N, N + nc)
            N += nc
            ctrl[name] = ("dyn", (Ac, Bc, Cc, Dc, r, 1.0 if s.input == "error" else -1.0))
        elif isinstance(s, ObserverGain):
            if C is None:
                raise ConfigError(f, "observer gains need a linear plant (A, B, C)")
            Lg = matrix(s.L, f"{f}.L", (n, p), what="(states, outputs)")
            Kg = None if s.K is None else matrix(s.K, f"{f}.K", (m, n), what="(inputs, states)")
            ctrl[name] = ("obs", (Lg, Kg))
        else:
            ctrl[name] = ("none", None)
        if ctrl[name][0] in ("sf", "of", "dyn") and m == 0:
            raise ConfigError(f, "the plant has no control input (B has no columns)")
    if observers:
        blocks["observer"] = (n, 2 * n)
        N = 2 * n

    # the supervised output
    if output is None:
        if observers:
            Cs = np.hstack([np.eye(n), -np.eye(n)])
        elif C is not None:
            Cs = np.hstack([C, np.zeros((p, N - n))])
        else:
            Cs = None  # the nonlinear plant's outfcn
    else:
        Cs = matrix(output, "output")
        if Cs.shape[1] == n and N != n:
            Cs = np.hstack([Cs, np.zeros((Cs.shape[0], N - n))])
        if Cs.shape[1] != N:
            raise ConfigError("output", f"must have shape (outputs, {n}) (plant states) or (outputs, {N}) "
                                        f"(the whole state), got {Cs.shape}")
    q = Cs.shape[0] if Cs is not None else p
    if Cs is None and output_offset is not None:
        raise ConfigError("output_offset", "needs output= (a matrix C_s) for a nonlinear plant")
    offset = np.zeros(q) if output_offset is None else vector(output_offset, "output_offset", q)

    dist_fn, dist_src = _disturbance(disturbance, k, disturbance_params)

    xs = [f"x[{i}]" for i in range(N)]
    ds = [f"d[{j}]" for j in range(k)]
    src = []
    closed = {}
    plant_of: dict[str, str] = {}  # mode -> the name of its held plant's function (shared when equal)
    bodies: dict[str, str] = {}
    if isinstance(P, LinearPlant):
        for idx, name in enumerate(specs):
            M, c, Ed, U, u0, held = _closed_loop(P, ctrl, name, blocks, N, convention)
            closed[name] = {"A": M, "c": c, "E": Ed, "U": U, "u0": u0}
            rows = [affine(np.concatenate([M[r], Ed[r]]), c[r], xs + ds) for r in range(N)]
            src.append(function(f"rhs_{idx}", "t, x, d", rows))
            if U is not None:
                src.append(function(f"ctrl_{idx}", "t, x", [affine(U[j], u0[j], xs)
                                                               for j in range(U.shape[0])]))
            if held is not None:
                # the plant of held control (docs/sampled.md): X' = A_w X + c_w + B_w w + E d, w held
                Aw, cw, Bw = held
                closed[name]["held"] = {"A": Aw, "c": cw, "B": Bw}
                ws = [f"u[{j}]" for j in range(Bw.shape[1])]
                body = "\n".join(affine(np.concatenate([Aw[r], Bw[r], Ed[r]]), cw[r], xs + ws + ds)
                                 for r in range(N))
                if body not in bodies:
                    bodies[body] = f"plant_{idx}"
                    src.append(function(f"plant_{idx}", "t, x, u, d", body.split("\n")))
                plant_of[name] = bodies[body]
        extra = None
    else:
        extra = _nonlinear_sources(P, ctrl, specs, blocks, N, convention, src, plant_of)
    if Cs is not None:
        src.append(function("output", "x", [affine(Cs[r], -offset[r], xs) for r in range(q)]))
    src.append(dist_src)
    mod = load("\n".join(s for s in src if s), extra)
    mark_disturbance_reads(mod, k)  # (E's columns)
    if extra is not None:  # the generated functions call the plant's updfcn/outfcn with its params
        calls = {"UPD": ("plant.updfcn", P.system.updfcn), "PAR": ("plant.params", extra["PAR"])}
        if "OUTF" in extra:
            calls["OUTF"] = ("plant.outfcn", P.system.outfcn)
        for fname in list(vars(mod)):
            if fname.startswith(("rhs_", "ctrl_", "plant_")) or fname == "output":
                setattr(getattr(mod, fname), CALLS_USER, calls)
    if isinstance(P, LinearPlant):
        # affine in x (and in d: only without disturbance inputs is the length of d never in question)
        for idx, name in enumerate(specs):
            if not k:
                mark_affine(getattr(mod, f"rhs_{idx}"), N)
            if closed[name]["U"] is not None:
                mark_affine(getattr(mod, f"ctrl_{idx}"), closed[name]["U"].shape[0])
    fmodes = {}
    for idx, name in enumerate(specs):
        ctl = getattr(mod, f"ctrl_{idx}", None)
        held = getattr(mod, plant_of[name]) if name in plant_of else None  # None: no control to hold
        fmodes[name] = Mode(getattr(mod, f"rhs_{idx}"), ctl, _describe(ctrl[name]), plant=held)
    out_fn = mod.output
    d_fn = dist_fn if dist_fn is not None else getattr(mod, "disturbance", None)
    if disturbance is None and d_fn is not None:  # the generated d = 0 (method "expm" integrates it exactly)
        setattr(d_fn, ZERO_DISTURBANCE, True)
    for cl in closed.values():  # read-only metadata (method "expm" simulates with it: it cannot drift in place)
        for v in (*cl.values(), *cl.get("held", {}).values()):
            if isinstance(v, np.ndarray):
                v.setflags(write=False)
    for v in (Cs, offset):
        if isinstance(v, np.ndarray):
            v.setflags(write=False)
    model = {"kind": "linear" if isinstance(P, LinearPlant) else "nonlinear", "blocks": blocks,
             "convention": convention, "n_state": N, "output": Cs, "output_offset": offset, "closed_loop": closed}
    return SwitchedSystem(fmodes, out_fn, N, d_fn, params={**(params or {}), "model": model})


def _describe(c):
    kind = c[0]
    return {"sf": "state feedback u = -K x", "of": "output feedback u = -K y", "dyn": "dynamic controller",
            "obs": "observer gain L", "none": "no control"}[kind]


def _disturbance(disturbance, k, dparams):
    """``(callable or None, generated source)`` of the disturbance."""
    if disturbance is None:
        if k == 0:
            return None, ""
        return None, function("disturbance", "t", ["0.0"] * k)
    if k == 0:
        raise ConfigError("disturbance", "is given but the plant has no disturbance input (E has no columns)")
    if callable(disturbance):
        return disturbance, ""
    if isinstance(disturbance, (list, tuple)) and all(isinstance(e, str) for e in disturbance):
        if len(disturbance) != k:
            raise ConfigError("disturbance", f"must have {k} expressions (E has {k} columns), got {len(disturbance)}")
        from .symbolic import disturbance_source

        return None, disturbance_source(disturbance, dparams or {}, "disturbance")
    raise ConfigError("disturbance", f"must be a callable d(t) or a list of {k} expressions in t, "
                                     f"got {type(disturbance).__name__}")


def _closed_loop(P: LinearPlant, ctrl, name, blocks, N, convention):
    """``(A_cl, c, E_cl, U, u0, held)`` of mode ``name`` (``U = None``: no control reported).

    ``held = (A_w, c_w, B_w)`` is the mode's plant for held control, ``X' = A_w X + c_w + B_w w + E_cl d``
    with ``w`` the reported control ``U X + u0`` (so that ``A_cl = A_w + B_w U``, ``c = c_w + B_w u0``);
    ``None`` without control.  The closed loop itself is computed as before (its own sums), so the
    continuous rhs does not depend on this decomposition.
    """
    n, m = P.n, P.m
    A, B, C, E = P.A, P.B, P.C, P.E
    M = np.zeros((N, N))
    c = np.zeros(N)
    Ed = np.zeros((N, P.k))
    M[:n, :n] = A
    Ed[:n] = E
    kind, data = ctrl[name]
    U = u0 = None
    if kind == "obs":
        Lg, Kg = data
        Aw = M.copy()  # the held plant: x' = A x + B u + E d, z' = A z + B u + (L (y - C z) or held)
        M[n:, :n] = Lg @ C
        M[n:, n:] = A - Lg @ C
        if Kg is not None:
            # an observer-based controller: the observer is the controller's state and runs on the
            # measured output; only u = -K z is held (as for a dynamic controller)
            U = np.zeros((m, N))
            U[:, n:] = -Kg
            u0 = np.zeros(m)
            Aw[n:, :] = M[n:, :]
            Bw = np.vstack([B, B])
            M[:n, n:] += -B @ Kg
            M[n:, n:] += -B @ Kg
        else:  # the reported "control": the output injection L (y - C z), held as a whole
            U = np.zeros((n, N))
            U[:, :n] = Lg @ C
            U[:, n:] = -Lg @ C
            u0 = np.zeros(n)
            Aw[n:, n:] = A
            Bw = np.vstack([np.zeros((n, n)), np.eye(n)])
        return M, c, Ed, U, u0, (Aw, np.zeros(N), Bw)
    # every dynamic controller's dynamics (all of them: parallel; the active one only: active)
    for other, (kd, dd) in ctrl.items():
        if kd != "dyn" or (convention == "active" and other != name):
            continue
        a, b = blocks[f"controller:{other}"]
        Ac, Bc, Cc, Dc, r, sign = dd
        Ey = np.zeros((C.shape[0], N))
        Ey[:, :n] = -C if sign > 0 else C   # e = r - C x (error) or e = C x (output)
        e0 = r if sign > 0 else np.zeros(C.shape[0])
        M[a:b, a:b] += Ac
        M[a:b, :] += Bc @ Ey
        c[a:b] += Bc @ e0
    if kind == "sf":
        U = np.zeros((m, N))
        U[:, :n] = -data
        u0 = np.zeros(m)
    elif kind == "of":
        U = np.zeros((m, N))
        U[:, :n] = -data @ C
        u0 = np.zeros(m)
    elif kind == "dyn":
        Ac, Bc, Cc, Dc, r, sign = data
        a, b = blocks[f"controller:{name}"]
        Ey = np.zeros((C.shape[0], N))
        Ey[:, :n] = -C if sign > 0 else C
        e0 = r if sign > 0 else np.zeros(C.shape[0])
        U = np.zeros((m, N))
        U[:, a:b] = Cc
        U += Dc @ Ey
        u0 = Dc @ e0
        U, u0 = sign * U, sign * u0
    held = None
    if U is not None:
        # the held plant: everything but the control's term (the controllers' states keep evolving)
        held = (M.copy(), c.copy(), np.vstack([B, np.zeros((N - n, m))]))
        M += np.vstack([B @ U, np.zeros((N - n, N))])
        c[:n] += B @ u0
    return M, c, Ed, U, u0, held


def _updfcn_length(f, n):
    """``f`` if it has the plant's ``n`` entries (compiled by numba too: a constant message)."""
    if len(f) != n:
        raise ValueError("plant.updfcn returned a vector whose length is not the plant's number of states")
    return f


def _outfcn_length(y, p):
    """``y`` if it has the plant's ``p`` outputs."""
    if len(y) != p:
        raise ValueError("plant.outfcn returned a vector whose length is not the plant's number of outputs")
    return y


def _nonlinear_sources(P: NonlinearPlant, ctrl, specs, blocks, N, convention, src, plant_of):
    """Generated functions of a NonlinearIOSystem plant (they call its ``updfcn``/``outfcn``); returns their globals.

    ``plant_of`` receives mode -> the name of its held plant ``plant_<i>(t, x, u, d)``: the rhs with the
    held ``u`` in place of the control law (the controllers' states keep evolving on the measured output).
    """
    from numba.extending import register_jitable

    s = P.system
    n, m, p, k = P.n, P.m, P.p, P.k
    par = dict(s.params) if getattr(s, "params", None) else None
    g: dict[str, object] = {"UPD": register_jitable(s.updfcn), "PAR": par, "U0": np.zeros(m), "np": np,
                            "UPD_LEN": register_jitable(_updfcn_length), "OUTF_LEN": register_jitable(_outfcn_length)}
    if s.outfcn is not None:
        g["OUTF"] = register_jitable(s.outfcn)
    xs = [f"x[{i}]" for i in range(N)]
    ys = [f"y[{j}]" for j in range(p)]
    ds = [f"d[{j}]" for j in range(k)]
    y_line = ("y = OUTF_LEN(OUTF(0.0, x[0:%d], U0, PAR), %d)" % (n, p)) if s.outfcn is not None else "y = x"

    def u_exprs(name):
        kind, data = ctrl[name]
        if kind == "sf":
            return [affine(-data[j], 0.0, xs[:n]) for j in range(m)]
        if kind == "of":
            return [affine(-data[j], 0.0, ys) for j in range(m)]
        if kind == "dyn":
            Ac, Bc, Cc, Dc, r, sign = data
            a, b = blocks[f"controller:{name}"]
            # u = sign (Cc xc + Dc e), e = r - y (sign +1) or y (sign -1)
            De = -Dc if sign > 0 else Dc
            const = Dc @ r if sign > 0 else np.zeros(m)
            return [affine(sign * np.concatenate([Cc[j], De[j]]), sign * const[j], xs[a:b] + ys)
                    for j in range(m)]
        return None

    for idx, name in enumerate(specs):
        ue = u_exprs(name)
        lines = ["def rhs_%d(t, x, d):" % idx, "    " + y_line]
        uarr = ", ".join(ue) if ue else ", ".join(["0.0"] * m)
        lines.append(f"    u = np.array([{uarr}{',' if m == 1 else ''}], dtype=np.float64)" if m else
                     "    u = U0")
        lines.append(f"    f = UPD_LEN(UPD(t, x[0:{n}], u, PAR), {n})")
        rows = [affine(np.concatenate([[1.0], P.E[i]]), 0.0, [f"f[{i}]"] + ds) for i in range(n)]
        for other, (kd, dd) in ctrl.items():
            if kd != "dyn":
                continue
            a, b = blocks[f"controller:{other}"]
            Ac, Bc, Cc, Dc, r, sign = dd
            for i in range(b - a):
                if convention == "active" and other != name:
                    rows.append("0.0")
                    continue
                Be = -Bc[i] if sign > 0 else Bc[i]
                const = float(Bc[i] @ r) if sign > 0 else 0.0
                rows.append(affine(np.concatenate([Ac[i], Be]), const, xs[a:b] + ys))
        lines.append(f"    return {tuple_expr(rows)}")
        src.append("\n".join(lines) + "\n")
        if ue:
            # held control: the same lines with the held u in place of the control law
            held = [f"def plant_{idx}(t, x, uh, d):", "    " + y_line,
                    f"    u = np.array([{', '.join(f'uh[{j}]' for j in range(m))}{',' if m == 1 else ''}], "
                    "dtype=np.float64)", *lines[3:]]
            src.append("\n".join(held) + "\n")
            plant_of[name] = f"plant_{idx}"
            src.append("\n".join([f"def ctrl_{idx}(t, x):", "    " + y_line,
                                  f"    return {tuple_expr(ue)}"]) + "\n")
    if s.outfcn is not None:
        # the plant output (the supervised one unless output= is given: replaced by the matrix form then)
        src.append("\n".join(["def output(x):", "    " + y_line,
                              f"    return {tuple_expr(ys)}"]) + "\n")
    else:
        src.append(function("output", "x", [f"x[{i}]" for i in range(n)]))
    return g
