"""Compiled root and extremum search on a step's dense output (Brent's method, golden section)."""

from __future__ import annotations

import math

import numpy as np

from .kernel import dense_eval
from .primitives import _jit, _jit_inline, ptr, sys_call


@_jit_inline
def _s_at(sysfn, m, kind, ta, h, y_old, F, nF, tt, buf, n):
    dense_eval(kind, ta, h, y_old, F, nF, tt, buf, n)
    return sys_call(sysfn, 1, m, tt, ptr(buf), ptr(buf))


@_jit_inline
def _f_at(sysfn, op, m, kind, ta, h, y_old, F, nF, tt, buf, n):
    """``s`` (``op = 1``) or ``|u|`` (``op = 2``) of mode ``m`` at ``tt`` on the dense output."""
    dense_eval(kind, ta, h, y_old, F, nF, tt, buf, n)
    return sys_call(sysfn, op, m, tt, ptr(buf), ptr(buf))


@_jit
def _brent(sysfn, m, kind, ta, h, y_old, F, nF, buf, n, level, xa, xb, fa, fb, xtol, rtol, maxiter):
    """scipy's ``brentq`` (same iteration) on ``s(dense(t)) - level``; returns ``(root, f(root), finite)``."""
    xpre = xa
    xcur = xb
    xblk = 0.0
    fblk = 0.0
    spre = 0.0
    scur = 0.0
    fpre = fa
    fcur = fb
    if fpre == 0.0:
        return xpre, fpre, True
    if fcur == 0.0:
        return xcur, fcur, True
    for _ in range(maxiter):
        if fpre != 0.0 and fcur != 0.0 and ((fpre < 0.0) != (fcur < 0.0)):
            xblk = xpre
            fblk = fpre
            spre = xcur - xpre
            scur = spre
        if abs(fblk) < abs(fcur):
            xpre = xcur
            xcur = xblk
            xblk = xpre
            fpre = fcur
            fcur = fblk
            fblk = fpre
        delta = (xtol + rtol * abs(xcur)) / 2.0
        sbis = (xblk - xcur) / 2.0
        if fcur == 0.0 or abs(sbis) < delta:
            return xcur, fcur, True
        if abs(spre) > delta and abs(fcur) < abs(fpre):
            if xpre == xblk:
                stry = -fcur * (xcur - xpre) / (fcur - fpre)
            else:
                dpre = (fpre - fcur) / (xpre - xcur)
                dblk = (fblk - fcur) / (xblk - xcur)
                stry = -fcur * (fblk * dblk - fpre * dpre) / (dblk * dpre * (fblk - fpre))
            if 2.0 * abs(stry) < min(abs(spre), 3.0 * abs(sbis) - delta):
                spre = scur
                scur = stry
            else:
                spre = sbis
                scur = sbis
        else:
            spre = sbis
            scur = sbis
        xpre = xcur
        fpre = fcur
        if abs(scur) > delta:
            xcur += scur
        else:
            xcur += delta if sbis > 0 else -delta
        if not (xcur >= min(xa, xb) and xcur <= max(xa, xb)):
            # a non-finite interpolant may throw the iterate out of the bracket
            return xcur, fcur, False
        fcur = _s_at(sysfn, m, kind, ta, h, y_old, F, nF, xcur, buf, n) - level
        if not math.isfinite(fcur):
            return xcur, fcur, False
    return xcur, fcur, True


@_jit
def _extremum(sysfn, m, kind, ta, h, y_old, F, nF, buf, n, x1, x2, sign, xatol, maxfun, op=1):
    """Max (``sign > 0``) or min on ``[x1, x2]`` of ``s`` (``op = 1``) or ``|u|`` (``op = 2``) on the dense output.

    scipy's bounded Brent (``minimize_scalar(bounded)``), the same iteration.
    """
    sqrt_eps = math.sqrt(2.2e-16)
    golden_mean = 0.5 * (3.0 - math.sqrt(5.0))
    a = x1
    b = x2
    fulc = a + golden_mean * (b - a)
    nfc = fulc
    xf = fulc
    rat = 0.0
    e = 0.0
    x = xf
    fx = -sign * _f_at(sysfn, op, m, kind, ta, h, y_old, F, nF, x, buf, n)
    num = 1
    ffulc = fx
    fnfc = fx
    xm = 0.5 * (a + b)
    tol1 = sqrt_eps * abs(xf) + xatol / 3.0
    tol2 = 2.0 * tol1
    while abs(xf - xm) > (tol2 - 0.5 * (b - a)):
        golden = True
        if abs(e) > tol1:
            golden = False
            r = (xf - nfc) * (fx - ffulc)
            q = (xf - fulc) * (fx - fnfc)
            p = (xf - fulc) * q - (xf - nfc) * r
            q = 2.0 * (q - r)
            if q > 0.0:
                p = -p
            q = abs(q)
            r = e
            e = rat
            if (abs(p) < abs(0.5 * q * r)) and (p > q * (a - xf)) and (p < q * (b - xf)):
                rat = (p + 0.0) / q
                x = xf + rat
                if ((x - a) < tol2) or ((b - x) < tol2):
                    si = np.sign(xm - xf) + (1.0 if (xm - xf) == 0 else 0.0)
                    rat = tol1 * si
            else:
                golden = True
        if golden:
            if xf >= xm:
                e = a - xf
            else:
                e = b - xf
            rat = golden_mean * e
        si = np.sign(rat) + (1.0 if rat == 0 else 0.0)
        x = xf + si * max(abs(rat), tol1)
        fu = -sign * _f_at(sysfn, op, m, kind, ta, h, y_old, F, nF, x, buf, n)
        num += 1
        if fu <= fx:
            if x >= xf:
                a = xf
            else:
                b = xf
            fulc = nfc
            ffulc = fnfc
            nfc = xf
            fnfc = fx
            xf = x
            fx = fu
        else:
            if x < xf:
                a = x
            else:
                b = x
            if (fu <= fnfc) or (nfc == xf):
                fulc = nfc
                ffulc = fnfc
                nfc = x
                fnfc = fu
            elif (fu <= ffulc) or (fulc == xf) or (fulc == nfc):
                fulc = x
                ffulc = fu
        xm = 0.5 * (a + b)
        tol1 = sqrt_eps * abs(xf) + xatol / 3.0
        tol2 = 2.0 * tol1
        if num >= maxfun:
            break
    return xf, _f_at(sysfn, op, m, kind, ta, h, y_old, F, nF, xf, buf, n)
