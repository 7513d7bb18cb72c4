"""The scipy engine: steps scipy's ``OdeSolver`` classes, handles the hybrid logic in Python.

Between events a fresh solver (any scipy method: DOP853, RK45, Radau, BDF, LSODA…)
integrates the active mode on the augmented state ``z = (x, ∫|y|², ∫|u|², ∫_tail |y|²)``
up to the next breakpoint (horizon, start of the ``J_a`` window, end of a dwell).
After every accepted step the output norm is evaluated on the step's dense output
at ``event_points`` interior points; the first sub-interval in which an armed guard
fires is refined with Brent's method to near machine precision, the time nudged
by ulps so that the guard has truly fired, and the solver restarted there.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy import integrate, optimize

from ..core.result import SimulationResult, Status
from ..errors import ConfigError, Interrupted
from . import dense_check, logic, sigint
from . import status as messages
from .assemble import BatchColumns, build_result, columns_from_results, switch_log
from .options import solver_class
from .problem import Problem
from .sampling import SampledRun

EPS = np.finfo(float).eps



class _NonFinite(Exception):
    def __init__(self, t, what):
        self.t = t
        self.what = what


class _Stop(Exception):
    def __init__(self, status, message, **info):
        self.status = status
        self.message = message
        self.info = info


class _UserError(Exception):
    """A user function raised, or returned a result of another length than at ``(t0, x0)``."""

    def __init__(self, field, t, message, exc=None, **info):
        self.field = field
        self.t = t
        self.message = message
        self.exc = exc
        self.info = info


def _guarded(fn, field, n_expected, with_t=True):
    """``fn`` wrapped so that an exception, or a result of another length than ``n_expected``, is a :class:`_UserError`.

    The result comes back as a 1-D float array (a scalar counts as length 1, like the probe).
    """

    def call(*args):
        try:
            r = fn(*args)
        except (_NonFinite, _Stop, _UserError):
            raise
        except Exception as exc:
            t = args[0] if with_t else math.nan
            raise _UserError(field, t, f"{field} raised {type(exc).__name__}: {exc}", exc) from exc
        a = np.asarray(r)
        if a.dtype.kind not in "fiub":
            t = args[0] if with_t else math.nan
            raise _UserError(field, t, f"{field} returned values of type {a.dtype} (real numbers expected)")
        a = a.astype(float, copy=False).reshape(-1) if a.ndim <= 1 else a
        if a.ndim != 1 or a.shape[0] != n_expected:
            t = args[0] if with_t else math.nan
            raise _UserError(field, t, f"{field} returned {a.shape[0] if a.ndim == 1 else a.shape} values, "
                                       f"{n_expected} at (t0, x0): a user function must keep the length of its "
                                       f"result", length=(a.shape[0] if a.ndim == 1 else -1), expected_length=n_expected)
        return a

    return call


def root_in(f, a: float, b: float, fa_sign_ok) -> float:
    """Root of ``f`` on ``[a, b]`` (``f(b)`` has fired, ``f(a)`` has not), nudged so ``fa_sign_ok(b)`` holds.

    ``fa_sign_ok(t)`` is the fired-condition at ``t``.  Brent's method to
    ``xtol = 4 eps max(1, |b|)``; then the root is moved by at most 64 ulps
    towards ``b`` until the guard has fired there, so it cannot fire again.
    """
    fa, fb = f(a), f(b)
    if fa == 0.0:
        r = a
    elif not (math.isfinite(fa) and math.isfinite(fb)):
        raise _NonFinite(b, "output")
    else:
        r = optimize.brentq(f, a, b, xtol=4 * EPS * max(1.0, abs(b)), rtol=4 * EPS, maxiter=200)
    for _ in range(64):
        if fa_sign_ok(r) or r >= b:
            break
        r = min(np.nextafter(r, math.inf), b)
    return r


def _held_norm(u) -> float:
    """``|u|`` of a held control (0 for ``None``: a mode without a control holds nothing)."""
    return 0.0 if u is None else math.sqrt(float(np.dot(u, u)))


def check(P: Problem) -> None:
    """Nothing beyond :func:`supervisory.engine.problem.prepare`: the scipy engine compiles nothing."""


def run(P: Problem) -> SimulationResult:
    """Simulate the validated problem ``P`` (:func:`supervisory.engine.problem.prepare`) with scipy's solvers.

    Ctrl-C (on the main thread) ends the run after its current step: :class:`~supervisory.errors.Interrupted`
    with the partial result, status ``interrupted`` (:mod:`.sigint`; a second Ctrl-C stops at once).
    """
    with sigint.deferred() as pending:
        res = _run(P, pending)
    if res.status == Status.INTERRUPTED:
        raise Interrupted(f"{res.message} (the partial result: .partial)", res)
    if pending:  # (Ctrl-C after the run's last look: it had ended; the whole result)
        raise Interrupted("interrupted (Ctrl-C) as the run ended (the result: .partial)", res)
    return res


def _run(P: Problem, pending: list) -> SimulationResult:
    """:func:`run`; ``pending`` becomes non-empty when Ctrl-C asks the run to stop (:func:`.sigint.deferred`)."""
    method = P.options.method
    cls = solver_class(method)  # checked in prepare

    sysm = P.system
    spec = P.spec
    n = sysm.n_state
    names = spec.mode_names
    modes = [sysm.modes[nm] for nm in names]
    # the user's functions: an exception or a result of another length ends the run (status user_error)
    h = _guarded(sysm.output, "system.output", P.n_output, with_t=False)
    dist = _guarded(sysm.disturbance_fn(), "system.disturbance", P.n_disturbance)
    rhs_of = {i: _guarded(modes[i].rhs, f"system.modes[{names[i]!r}].rhs", n) for i in set(spec.mode_index.tolist())}
    ctrl_of = {i: (None if modes[i].control is None else
                   _guarded(modes[i].control, f"system.modes[{names[i]!r}].control", P.control_lengths[i]))
               for i in set(spec.mode_index.tolist())}
    SP = P.sampling  # a sampled supervisor's plan (docs/sampled.md), else None
    hold = SP is not None and SP.hold_control
    plant_of = {i: _guarded(modes[i].plant, f"system.modes[{names[i]!r}].plant", n)
                for i in set(spec.mode_index.tolist()) if modes[i].control is not None} if hold else {}
    bps = P.breakpoints
    ib = 0  # the first declared breakpoint after the segment's start
    levels, entry = spec.levels, spec.entry
    kind = spec.kind
    t0, t1 = P.t0, P.t1
    K = P.options.event_points
    frac = np.arange(1, K + 1) / K
    atol = np.concatenate([np.broadcast_to(np.asarray(P.options.atol, float), (n,)), np.full(3, np.min(P.options.atol))])
    rtol = float(np.min(P.options.rtol))
    blow = P.options.blow_up

    def s_of(x):
        # scaled norm: no underflow for |y| ~ 1e-300, no overflow for |y| ~ 1e300
        y = h(x)
        if y.shape[0] == 1:
            return abs(float(y[0]))
        return logic.norm2(y)

    def make_fun(mi, tail_on, t_lo, t_hi, u_held=None):
        # t_lo, t_hi: the user's functions see t clamped one ulp inside a declared breakpoint that bounds
        # the segment (-inf / inf otherwise: t itself); u_held: the held control (hold_control)
        rhs = rhs_of[mi]
        ctrl = ctrl_of[mi]
        if u_held is not None:
            plant = plant_of[mi]
            rhs = lambda t, x, d: plant(t, x, u_held, d)  # noqa: E731
            uu_held = float(np.dot(u_held, u_held))
            ctrl = None
        out = np.empty(n + 3)

        def fun(t, z):
            x = z[:n]
            t = min(max(t, t_lo), t_hi)
            d = dist(t)
            dx = rhs(t, x, d)
            y = h(x)
            yy = float(np.dot(y, y))
            if u_held is not None:
                uu = uu_held
            elif ctrl is None:
                uu = 0.0
            else:
                u = ctrl(t, x)
                uu = float(np.dot(u, u))
            r = out.copy()
            r[:n] = dx
            r[n] = yy
            r[n + 1] = uu
            r[n + 2] = yy if tail_on else 0.0
            if not np.all(np.isfinite(r)):
                raise _NonFinite(t, "rhs")
            return r

        return fun

    def u_norm(mi, t, x):
        ctrl = ctrl_of[mi]
        if ctrl is None:
            return 0.0
        u = ctrl(t, x)
        return math.sqrt(float(np.dot(u, u)))

    # --- state of the hybrid loop -------------------------------------------------
    t = t0
    z = np.concatenate([P.x0, np.zeros(3)])
    s_cur = s_of(P.x0)
    q = 0 if kind == logic.KIND_FIXED else logic.interval_of(levels, s_cur)
    q0 = q
    tail_on = t >= P.options.tail_start
    lo, lo_t, hi, hi_t = -math.inf, logic.NO_TARGET, math.inf, logic.NO_TARGET
    dwell_end = math.inf
    keep_log = P.options.keep_log
    log_t, log_f, log_to, log_s = [], [], [], []
    samp_t, samp_x, samp_q = [], [], []
    te = P.options.t_eval if keep_log else np.zeros(0)  # only metrics are kept: no samples either
    ie = 0
    n_steps = 0
    n_rhs = 0
    peak_y = s_cur
    peak_u = u_norm(int(spec.mode_index[q]), t0, P.x0)
    L = P.options.settle_level
    settle_t = (t0 if s_cur < L else None) if L is not None else None
    status, message, info = Status.COMPLETED, messages.COMPLETED, {}
    t_run, z_run = t, z.copy()
    at_start = None  # a _UserError of the supervisor's set-up at t0 (the first dwell time)

    def dwell_of(k, s):
        if spec.dwell_fn is not None:
            try:
                return P.supervisor.dwell_time(k, s)
            except ConfigError as exc:  # a dwell time out of range: the run ends, its partial result kept
                raise _UserError("supervisor.dwell", t_run, f"supervisor.dwell({k}, {s:.17g}) at t={t_run:.17g}: "
                                 f"{exc.reason}", None, interval=k, s=s) from exc
            except Exception as exc:
                raise _UserError("supervisor.dwell", t_run, f"supervisor.dwell raised {type(exc).__name__}: {exc}",
                                 exc, interval=k, s=s) from exc
        return float(spec.dwell[k])

    def arm_after_switch(tnow, s):
        nonlocal lo, lo_t, hi, hi_t, dwell_end
        if SP is not None:
            return  # a sampled supervisor decides at its samples only: no guards, no dwell breakpoint
        if kind == logic.KIND_HYSTERESIS:
            lo, lo_t, hi, hi_t = logic.hysteresis_guards(levels, entry, q)
        elif kind == logic.KIND_DWELL:
            lo, lo_t, hi, hi_t = -math.inf, logic.NO_TARGET, math.inf, logic.NO_TARGET
            dwell_end = tnow + dwell_of(q, s)
            if dwell_end <= tnow:
                end_of_dwell(tnow, s)

    n_sw, last_sw, min_gap = 0, math.nan, math.inf  # switch statistics when the log is not kept
    smp, u_hold, log_sampled, sampled_why = None, None, [], None  # sampled supervisors (docs/sampled.md)

    def do_switch(tnow, k, s):
        nonlocal q, n_sw, last_sw, min_gap
        if n_sw >= P.options.max_switches:
            raise _Stop(Status.MAX_SWITCHES, messages.max_switches(P.options.max_switches, tnow))
        if keep_log:
            log_t.append(tnow)
            log_f.append(q)
            log_to.append(k)
            log_s.append(s)
            if SP is not None:
                log_sampled.append(sampled_why)
        if n_sw:
            min_gap = min(min_gap, tnow - last_sw)
        n_sw += 1
        last_sw = tnow
        q = k
        arm_after_switch(tnow, s)

    def end_of_dwell(tnow, s):
        nonlocal lo, lo_t, hi, hi_t, dwell_end
        dwell_end = math.inf
        k = logic.band_of(levels, entry, s)
        if k != logic.NO_TARGET and k != q:
            do_switch(tnow, k, s)
        else:
            lo, lo_t, hi, hi_t = logic.dwell_guards(levels, entry, q, s)

    def record_until(tlim, dense, inclusive):
        nonlocal ie
        while ie < te.shape[0] and (te[ie] < tlim or (inclusive and te[ie] == tlim)):
            samp_t.append(te[ie])
            samp_x.append(dense(te[ie])[:n])
            samp_q.append(q)
            ie += 1

    def track(ts_, ss_, xs_, mi, dense):
        # peaks and settling time over the evaluated samples ts_[0] (known) .. ts_[-1]
        # (maxima of the continuous signals: searched on the dense output where logic.peak_window says one
        # may lie between the points; docs/numerics.md, "Peaks")
        nonlocal peak_y, peak_u, settle_t
        m = max(ss_)
        if m > peak_y:
            peak_y = m
        tarr = np.asarray(ts_, dtype=float)

        def window_max(vals, level, fs):
            # level, or the larger maximum of fs where logic.peak_window says one may lie between the points
            wa, wb = logic.peak_window(tarr, vals, len(ts_), level)
            if wa < wb:
                _tm, vm = extremum(fs, wa, wb, 1.0)
                if vm > level:
                    return vm
            return level

        peak_y = window_max(np.asarray(ss_, dtype=float), peak_y, lambda tt: s_of(dense(tt)[:n]))
        if hold:
            pass  # the held control is constant on the segment: its peak is taken when it is applied
        elif ctrl_of[mi] is not None and len(ts_) > 1:
            x_start = xs_[0] if xs_[0] is not None else dense(ts_[0])[:n]
            uv = np.array([u_norm(mi, ts_[0], x_start)] + [u_norm(mi, ts_[j], xs_[j]) for j in range(1, len(ts_))])
            # uv[0] counts: after a switch it is the new mode's |u| at the switch instant (u is
            # right-continuous there), a value no earlier step has seen
            v = float(np.max(uv))
            if v >= peak_u:
                v = window_max(uv, max(v, peak_u), lambda tt: u_norm(mi, tt, dense(tt)[:n]))
            if v > peak_u:
                peak_u = v
        if L is not None:
            j = logic.next_sample_level(np.asarray(ss_), L)
            if j == len(ss_) - 1:
                settle_t = None
            elif j >= 0:
                a, b = ts_[j], ts_[j + 1]
                f = lambda tt: s_of(dense(tt)[:n]) - L  # noqa: E731
                fa, fb = f(a), f(b)
                settle_t = b if fa == 0.0 and fb == 0.0 else (
                    a if fa < 0.0 else optimize.brentq(f, a, b, xtol=4 * EPS * max(1.0, abs(b)), rtol=4 * EPS))

    if SP is not None:
        smp = SampledRun(SP, spec, dwell_of, h, s_of)
        if hold:
            # the power-up mode's output at (t0, x0) (None: a mode without a control holds nothing, docs/sampled.md)
            c0 = ctrl_of[int(spec.mode_index[q])]
            u_hold = None if c0 is None else np.asarray(c0(t0, P.x0), dtype=float)
            peak_u = _held_norm(u_hold)
        if smp.n and SP.times[0] == t0 and SP.delay == 0.0:
            # the first sample at t0 decides the initial interval at once (no switch)
            q, u0 = smp.sample(t0, P.x0, ctrl_of, hold)
            q0 = q
            if hold:
                u_hold = u0
                peak_u = _held_norm(u_hold)
            else:
                peak_u = u_norm(int(spec.mode_index[q]), t0, P.x0)
    elif kind == logic.KIND_HYSTERESIS:
        lo, lo_t, hi, hi_t = logic.hysteresis_guards(levels, entry, q)
    elif kind == logic.KIND_DWELL:
        try:
            arm_after_switch(t0, s_cur)
        except _UserError as ue:  # the first dwell time (at t0) raised or is out of range: ends the run below
            at_start = ue

    def sampled_instant(tnow):
        # a sampled supervisor at tnow: first the effect of the pending decision, then the sample
        nonlocal u_hold, peak_u, sampled_why
        for eff in smp.instant(tnow, z[:n], ctrl_of, hold):
            qn, un, sampled_why = eff
            if hold:
                u_hold = un
                peak_u = max(peak_u, _held_norm(un))
            if qn != q:
                do_switch(tnow, qn, s_of(z[:n]))

    def extremum(fs, a, b, sign):
        # max (sign > 0) or min (sign < 0) of fs on [a, b]: bounded Brent on the interpolant
        res = optimize.minimize_scalar(lambda tt: -sign * fs(tt), bounds=(a, b), method="bounded",
                                       options=dict(xatol=4 * EPS * max(1.0, abs(b)), maxiter=200))
        tm = float(res.x)
        return tm, fs(tm)

    # the step-size proposal of the last accepted step (restart_step="previous"; NaN before the first)
    restart_prev = P.options.restart_step == "previous"
    h_prev = math.nan

    explicit = cls in (integrate.RK23, integrate.RK45, integrate.DOP853)
    # DOP853's dense output uses 3 stages no error estimate checks: used only when consistent (dense_check)
    check_dense = isinstance(cls, type) and issubclass(cls, integrate.DOP853)
    n_dense_reject = 0
    dense_rejected = False
    hint = messages.STIFF_HINT if explicit else ""

    dir0 = 0  # the direction of s after the last switch while its first sub-interval is unchecked
    try:
        if at_start is not None:
            raise at_start
        while t < t1:
            # a switch exactly at the start of the J_a window opens the window too
            if not tail_on and t >= P.options.tail_start:
                tail_on = True
            if smp is not None:
                sampled_instant(t)  # (a sample or a delayed decision's effect due at t: before any stop at t)
            if pending:  # Ctrl-C: the run ends here, at its last accepted state
                raise _Stop(Status.INTERRUPTED, messages.interrupted(t_run))
            mi = int(spec.mode_index[q])
            # samples at (or before) the segment start carry the current interval
            while ie < te.shape[0] and te[ie] <= t:
                samp_t.append(te[ie])
                samp_x.append(z[:n].copy())
                samp_q.append(q)
                ie += 1
            nb = t1
            if not tail_on and P.options.tail_start > t:
                nb = min(nb, P.options.tail_start)
            if dwell_end > t:
                nb = min(nb, dwell_end)
            if smp is not None:
                nb = min(nb, smp.next_instant(t))
            # declared breakpoints: the segment ends at the next one; the user's functions see t one ulp
            # inside a breakpoint that bounds the segment (their one-sided values there)
            while ib < bps.shape[0] and bps[ib] <= t:
                ib += 1
            t_lo = math.nextafter(t, math.inf) if (ib > 0 and bps[ib - 1] == t) else -math.inf
            t_hi = math.inf
            if ib < bps.shape[0] and bps[ib] <= nb:
                nb = float(bps[ib])
                t_hi = math.nextafter(nb, -math.inf)
            fun = make_fun(mi, tail_on, t_lo, t_hi, u_hold if hold else None)

            def new_solver(ts_, zs_, max_step, fun=fun, nb=nb, first=None):
                kw = dict(rtol=rtol, atol=atol)
                if cls is not integrate.LSODA or math.isfinite(max_step):
                    kw["max_step"] = max_step
                if first is not None:  # a retry of a step whose dense output was inconsistent
                    kw["first_step"] = min(first, nb - ts_, max_step)
                elif P.options.first_step is not None:
                    kw["first_step"] = min(P.options.first_step, nb - ts_, max_step)
                elif max_step < P.options.max_step:  # a retry: no initial-step probe beyond the failure
                    kw["first_step"] = min(max_step, nb - ts_)
                elif restart_prev and h_prev > 0.0:
                    # restart_step="previous": the step-size proposal of the last accepted step
                    kw["first_step"] = min(h_prev, nb - ts_, max_step)
                return cls(fun, ts_, zs_, nb, **kw)

            # A mode that fails (NaN/Inf) inside a step: restart from the last finite state with a
            # max_step of half the distance to the failure, so that the failure time is located (and a
            # guard before it still fires).  Bounded: at most 100 restarts per segment.
            t_bad = math.inf
            n_retry = 0

            def stop_non_finite(t_ok, z_ok):
                nm = names[spec.mode_index[q]]
                raise _Stop(
                    Status.NON_FINITE,
                    messages.non_finite_mode(nm, t_bad, t_ok),
                    t_fail=float(t_bad), mode=nm, t_last=float(t_ok), x_last=np.array(z_ok[:n]),
                )

            def retry(t_ok, z_ok):
                nonlocal n_retry
                while True:
                    gap = t_bad - t_ok
                    n_retry += 1
                    if n_retry > 100 or not gap > 1e-12 * max(1.0, abs(t_ok)):
                        stop_non_finite(t_ok, z_ok)
                    try:
                        return new_solver(t_ok, z_ok, min(P.options.max_step, 0.5 * gap))
                    except _NonFinite as nf2:
                        note_bad(nf2.t)

            def note_bad(tb_):
                nonlocal t_bad
                t_bad = min(t_bad, float(tb_))

            try:
                solver = new_solver(t, z, P.options.max_step)
            except _NonFinite as nf:
                note_bad(nf.t)
                solver = retry(t, z.copy())
            s_prev = s_cur
            switched = False
            while solver.status == "running":
                if pending:
                    raise _Stop(Status.INTERRUPTED, messages.interrupted(t_run))
                try:
                    solver.step()
                except _NonFinite as nf:
                    note_bad(nf.t)
                    n_rhs += solver.nfev
                    solver = retry(float(solver.t), np.array(solver.y))
                    continue
                n_rhs += solver.nfev
                solver.nfev = 0
                if solver.status == "failed":
                    if math.isfinite(t_bad):  # the step collapsed while closing in on a failure of the mode
                        stop_non_finite(float(solver.t), np.array(solver.y))
                    if dense_rejected:
                        raise _Stop(
                            Status.STEP_SIZE,
                            messages.dense_inconsistent(solver.t, names[spec.mode_index[q]], method),
                            t_fail=float(solver.t), mode=names[spec.mode_index[q]],
                        )
                    raise _Stop(
                        Status.STEP_SIZE,
                        messages.step_collapse(solver.t, names[spec.mode_index[q]], method, messages.STIFF_HINT),
                        t_fail=float(solver.t), mode=names[spec.mode_index[q]],
                    )
                n_steps += 1
                if n_steps > P.options.max_steps:
                    raise _Stop(Status.STEP_SIZE, messages.step_limit(P.options.max_steps, solver.t,
                                                                      names[spec.mode_index[q]], method, hint),
                                t_fail=float(solver.t), mode=names[spec.mode_index[q]])
                ta, tb = solver.t_old, solver.t
                try:
                    dense = solver.dense_output()
                except _NonFinite as nf:  # DOP853's extra dense-output stages
                    note_bad(nf.t)
                    solver = retry(float(ta), np.array(getattr(solver, "y_old", z)))
                    continue
                if check_dense and not dense_check.dense_consistent_np(
                        solver.K_extended, dense_check.N_MAIN_DOP853, tb - ta, solver.y_old, solver.y, atol, rtol):
                    # the extra stages saw what the step's main stages did not (a feature narrower than the
                    # step, engine/dense_check.py): this interpolant is not used; retried with half the step
                    n_steps -= 1
                    n_dense_reject += 1
                    dense_rejected = True
                    solver = new_solver(float(ta), np.array(solver.y_old), P.options.max_step, first=0.5 * (tb - ta))
                    continue
                dense_rejected = False
                h_prev = float(getattr(solver, "h_abs", math.nan))
                ts = ta + (tb - ta) * frac
                ts[-1] = tb
                Z = dense(ts)
                X = Z[:n].T
                if np.max(np.abs(X)) > blow:
                    jb = int(np.argmax(np.max(np.abs(X), axis=1) > blow))
                    raise _Stop(
                        Status.BLOW_UP,
                        messages.blow_up(blow, ts[jb], names[spec.mode_index[q]]),
                        t_fail=float(ts[jb]), mode=names[spec.mode_index[q]],
                    )
                svals = [s_prev] + [s_of(X[j]) for j in range(K)]
                if not all(math.isfinite(v) for v in svals):
                    raise _Stop(Status.NON_FINITE, messages.non_finite_output(tb), t_fail=float(tb),
                                mode=names[spec.mode_index[q]])
                tl = [ta] + list(ts)
                xl = [None] + list(X)
                i, which = logic.first_crossing(np.asarray(svals), lo, hi)
                ba, bb = (tl[i - 1], tl[i]) if i > 0 else (None, None)
                # excursions beyond a level that start and end between two samples (a touch with a tiny
                # overshoot): parabolic detector on each triple of samples before the first sign change,
                # then the extremum of s on the interpolant decides
                sfun = lambda tt: s_of(dense(tt)[:n])  # noqa: E731
                if dir0 != 0:
                    # the first step after a switch: s left it falling (a lo guard fired) or rising (hi); ending
                    # the first sub-interval on the other side, it turned inside it, where a V-shaped dip of
                    # |y| (y through 0) or a sharp peak shows at no point: searched there
                    sg = dir0
                    if ((svals[1] > svals[0]) if sg < 0 else (svals[1] < svals[0])) and math.isfinite(
                            lo if sg < 0 else hi):
                        tm, sm = extremum(sfun, tl[0], tl[1], sg)
                        if (sm < lo) if sg < 0 else (sm > hi):
                            i, which, ba, bb = 1, sg, tl[0], tm
                    dir0 = 0
                for c in range(1, (i if i > 0 else K)):
                    hit = 0
                    for sg, lev in ((1, hi), (-1, lo)):
                        if logic.peak_candidate(tl[c - 1], tl[c], tl[c + 1], svals[c - 1], svals[c],
                                                svals[c + 1], lev, sg):
                            tm, sm = extremum(sfun, tl[c - 1], tl[c + 1], sg)
                            if (sm > hi) if sg > 0 else (sm < lo):
                                if hit == 0 or tm < bb:
                                    hit, ba, bb = sg, tl[c - 1], tm
                    if hit:
                        i, which = c + 1, hit
                        break
                if i > 0:
                    level = lo if which < 0 else hi
                    target = lo_t if which < 0 else hi_t

                    def g(tt, level=level):
                        return s_of(dense(tt)[:n]) - level

                    if which < 0:
                        fired = lambda tt: s_of(dense(tt)[:n]) < lo  # noqa: E731
                    else:
                        fired = lambda tt: s_of(dense(tt)[:n]) > hi  # noqa: E731
                    r = root_in(g, ba, bb, fired)
                    zr = dense(r)
                    sr = s_of(zr[:n])
                    record_until(r, dense, inclusive=False)
                    kk = [j for j in range(i) if tl[j] < r]
                    track([tl[j] for j in kk] + [r], [svals[j] for j in kk] + [sr],
                          [xl[j] for j in kk] + [zr[:n]], mi, dense)
                    t, z, s_cur = r, zr, sr
                    t_run, z_run = r, zr
                    do_switch(r, target, sr)
                    dir0 = which
                    switched = True
                    break
                finished = solver.status == "finished"
                record_until(tb, dense, inclusive=not finished)
                track(tl, svals, xl, mi, dense)
                t_run, z_run = tb, solver.y.copy()
                s_prev = svals[-1]
                if tb > t_bad and solver.status == "running":
                    # past a transient failure: back to the normal step limit
                    t_bad, n_retry = math.inf, 0
                    solver = new_solver(float(tb), solver.y.copy(), P.options.max_step)
            if switched:
                continue
            t = nb
            z = solver.y.copy()
            s_cur = s_prev
            if P.options.tail_start <= t and not tail_on:
                tail_on = True
            if dwell_end <= t:
                end_of_dwell(t, s_cur)
        if smp is not None:
            sampled_instant(t)  # a sample (or an effect) exactly at t1
    except _Stop as stop:
        status, message, info = stop.status, stop.message, stop.info
        t, z = t_run, z_run
    except _UserError as ue:
        # a user function raised, returned another length, or a dwell time was out of range: the run ends
        # with its partial result up to the last accepted step (the exception itself in info)
        status = Status.USER_ERROR
        when = "" if not math.isfinite(ue.t) else f" at t={ue.t:.17g}"
        message = f"{ue.message}{when} in mode {names[spec.mode_index[q]]!r}" if "at t=" not in ue.message else (
            f"{ue.message} in mode {names[spec.mode_index[q]]!r}")
        info = {"t_fail": float(ue.t) if math.isfinite(ue.t) else float(t_run), "mode": names[spec.mode_index[q]],
                "function": ue.field, **ue.info}
        if ue.exc is not None:
            info["exception"] = ue.exc
        t, z = t_run, z_run
    # remaining samples at the final time of the run
    while ie < te.shape[0] and te[ie] <= t:
        samp_t.append(te[ie])
        samp_x.append(z[:n].copy())
        samp_q.append(q)
        ie += 1
    log = switch_log(spec, log_t, log_f, log_to, log_s, sampled=log_sampled if smp is not None else None)
    info = {"engine": "scipy", "method": getattr(cls, "__name__", str(cls)), "rtol": P.options.rtol, "atol": P.options.atol,
            "dense_rejections": n_dense_reject, **info}
    res = build_result(
        P, samples_t=samp_t, samples_x=samp_x, samples_q=samp_q, log=log, quad=z[n:n + 3], peak_y=peak_y,
        peak_u=peak_u, settle_t=settle_t, t_final=t, status=status, message=message, n_steps=n_steps,
        n_rhs=n_rhs, q0=q0, info=info, n_switches=n_sw, q_final=q,
    )
    if not keep_log:
        res = dataclasses.replace(res, metrics={**res.metrics, "min_gap": float(min_gap)})
    if smp is not None:
        res = dataclasses.replace(res, metrics={**res.metrics, "n_samples": float(smp.k), "noise_flips": float(smp.flips)},
                                  sampled=smp.record() if keep_log else None)
    return res


def run_batch(P: Problem, x0s: np.ndarray, workers: int = 1) -> BatchColumns:
    """The runs of ``P`` from every row of ``x0s``, one by one with :func:`run` (``workers`` is ignored: one core).

    ``P``'s own ``x0`` is not run.  Slow; for checks against the compiled engine.  Ctrl-C stops the batch
    after the current step of its current run: :class:`~supervisory.errors.Interrupted` without a partial
    result, as on the numba engine.
    """
    rows = np.asarray(x0s, dtype=float)
    results = []
    for x in rows:
        try:
            results.append(run(dataclasses.replace(P, x0=np.array(x, dtype=float))))
        except Interrupted:
            raise Interrupted(f"interrupted: the batch of {rows.shape[0]} runs stopped") from None
    return columns_from_results(P, results, {"engine": "scipy", "method": str(P.options.method), "workers": 1})
