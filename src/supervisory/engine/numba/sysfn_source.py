"""The generated source of the system function ``sysfn(op, m, t, zp, outp, tab)`` (:mod:`.sysfn` compiles it).

One function of plain code per system: the user's right-hand sides, controls, output, disturbance and dwell
function called at fixed call sites, their results checked for length, and the operations the compiled loops
ask for (``op``: the right-hand side with the quadratures' integrands, ``|y|``, ``|u|``, their values at many
points, a sample's output, a sampled supervisor's measurement and held control).
"""

from __future__ import annotations

from .primitives import DWELL_RAISED, FN_CONTROL, FN_DISTURBANCE, FN_OUTPUT, FN_RHS, raised_code


def _sumsq(var, vk, acc, w, indent):
    """Generated lines adding ``|var|²`` to ``acc`` (unrolled for tuples)."""
    if vk[0] == "tuple":
        terms = " + ".join(f"{var}[{k}] * {var}[{k}]" for k in range(vk[1])) or "0.0"
        w(f"{indent}{acc} += {terms}")
    else:
        w(f"{indent}for k in range({var}.shape[0]):")
        w(f"{indent}    {acc} += {var}[k] * {var}[k]")


def _as_floats(var, vk, w, indent):
    """Generated line turning a tuple result into a homogeneous float tuple (so ``norm2`` can index it)."""
    if vk[0] == "tuple":
        items = ", ".join(f"float({var}[{k}])" for k in range(vk[1]))
        w(f"{indent}{var} = ({items}{',' if vk[1] == 1 else ''})")


def _gen_source(n, used, ctrl_of, has_dwell, kinds, lengths, guarded=False, hold=False, direct=False):
    """The source of the system function ``sysfn(op, m, t, zp, outp, tab)`` (ops in the comments below).

    Every user function is called as ``NAME(tab, ...)``: through the system's table of addresses
    (:func:`.primitives.slot_call`), so the source and its machine code hold no user function.
    ``direct``: called as ``NAME(...)``, the compiled user functions themselves (linked into ``sysfn``
    and inlined by LLVM: the fast variant, compiled per system, :func:`.sysfn.compile_system`).

    ``lengths``: what the probe at ``(t0, x0)`` found (``"OUT"``, ``"DIST"``, ``"CTRL_<i>"``).  A result
    returned as an array has its length checked on every evaluation (a tuple's is fixed by its type):
    op 0 then fills its output with NaN and returns :func:`supervisory.engine.length_code`, the
    other ops return NaN, so that a result of another length can never be read or written out of bounds.
    ``guarded``: every user call is wrapped in ``try/except`` (the variant a run falls back to when a user
    function raised: ~3 % slower, so not the default).  ``hold``: a sampled supervisor holds the control
    (docs/sampled.md): op 0 with ``m < 0`` (the plants ``PLANT_<i>`` of the modes with a control, driven by
    the control held at the address ``-m``) and op 9 (the control at a sample); only then, so the source,
    the compile and the cache of every other run are the same as without them.
    """
    L = []
    w = L.append
    T = "" if direct else "tab, "  # the first argument of a user call through the table

    def fail(indent, op0, code, other="math.nan"):
        # generated end of an evaluation that failed: op 0 fills its output with NaN and returns ``code``,
        # the other ops return ``other``
        if op0:
            w(f"{indent}for k in range({n + 3}):")
            w(f"{indent}    out[k] = math.nan")
            w(f"{indent}return {code}")
        else:
            w(f"{indent}return {other}")

    def call(var, expr, fn, indent, op0, raised=None):
        # generated call of a user function; guarded: an exception it raises ends the evaluation (op 0: NaN
        # and the code of raised_code; other ops: NaN, or ``raised``), it never unwinds the compiled loop
        if not guarded:
            w(f"{indent}{var} = {expr}")
            return
        w(f"{indent}try:")
        w(f"{indent}    {var} = {expr}")
        w(f"{indent}except Exception:")
        fail(indent + "    ", op0, repr(raised_code(fn)), "math.nan" if raised is None else repr(raised))

    def check(var, key, fn, indent, op0):
        # generated length check of an array result (nothing for a tuple: its length is its type)
        if kinds[key][0] != "array":
            return
        w(f"{indent}if {var}.shape[0] != {lengths[key]}:")
        fail(indent + "    ", op0, f"-(1.0 + {fn} + 4.0 * {var}.shape[0])")

    def control(i, args, indent):
        # generated call of mode i's control outside op 0: its result checked and as floats, in u
        call("u", f"CTRL_{i}({T}{args})", FN_CONTROL, indent, False)
        check("u", f"CTRL_{i}", FN_CONTROL, indent, False)
        _as_floats("u", kinds[f"CTRL_{i}"], w, indent)

    # z and out are raw data pointers (no array structs, so no reference counting on the hot path)
    w("def sysfn(op, m, t, zp, outp, tab):")
    w("    if op == 0:  # the right-hand side first: the hot path")
    w(f"        x = VIEW(zp, {n})")
    w(f"        out = VIEW(outp, {n + 3})")
    call("d", f"DIST({T}t)", FN_DISTURBANCE, "        ", True)
    check("d", "DIST", FN_DISTURBANCE, "        ", True)
    w("        uu = 0.0")
    own = [i for i in used if f"RHS_{i}" in kinds]  # (with a held control, only the modes without one)
    held = [i for i in used if ctrl_of[i]] if hold else []
    nu = max((lengths[f"CTRL_{i}"] for i in held), default=0)
    if held:
        # a held control (docs/sampled.md): -m is the address of [mode, u...] (primitives.addr_of); the plant of
        # that mode driven by u, and |u|^2 the held control's
        w("        if m < 0:")
        w(f"            hb = VIEW(AT_ADDR(-m), {1 + nu})")
        w("            mh = TO_INT(hb[0])")
        for j, i in enumerate(held):
            mu = lengths[f"CTRL_{i}"]
            w(f"            {'if' if j == 0 else 'elif'} mh == {i}:")
            w(f"                u = hb[1:{1 + mu}]")
            call("dx", f"PLANT_{i}({T}t, x, u, d)", FN_RHS, "                ", True)
            check("dx", f"PLANT_{i}", FN_RHS, "                ", True)
            for k in range(n):
                w(f"                out[{k}] = dx[{k}]")
            _sumsq("u", ("tuple", mu), "uu", w, "                ")
        w("            else:")
        w(f"                for k in range({n}):")
        w("                    out[k] = math.nan")
    for j, i in enumerate(own):
        w(f"        {'if' if j == 0 and not held else 'elif'} m == {i}:")
        call("dx", f"RHS_{i}({T}t, x, d)", FN_RHS, "            ", True)
        check("dx", f"RHS_{i}", FN_RHS, "            ", True)
        for k in range(n):
            w(f"            out[{k}] = dx[{k}]")
        if ctrl_of[i]:
            call("u", f"CTRL_{i}({T}t, x)", FN_CONTROL, "            ", True)
            check("u", f"CTRL_{i}", FN_CONTROL, "            ", True)
            _sumsq("u", kinds[f"CTRL_{i}"], "uu", w, "            ")
    w("        else:")
    w(f"            for k in range({n}):")
    w("                out[k] = math.nan")
    call("y", f"OUT({T}x)", FN_OUTPUT, "        ", True)
    check("y", "OUT", FN_OUTPUT, "        ", True)
    w("        yy = 0.0")
    _sumsq("y", kinds["OUT"], "yy", w, "        ")
    w(f"        out[{n}] = yy")
    w(f"        out[{n + 1}] = uu")
    w("        return 0.0")
    w("    if op == 5 or op == 6:")
    w(f"        z = VIEW(zp, TO_INT(t) * {n + 3})")
    w("        out = VIEW(outp, TO_INT(t))")
    w("        x = z  # unused: ops 5 and 6 slice the rows of z themselves")
    w("    else:")
    w(f"        x = VIEW(zp, {n})")
    w(f"        out = VIEW(outp, {n + 3})")
    w("    if op == 1:")
    call("y", f"OUT({T}x)", FN_OUTPUT, "        ", False)
    check("y", "OUT", FN_OUTPUT, "        ", False)
    _as_floats("y", kinds["OUT"], w, "        ")
    w("        return NORM(y)")
    w("    elif op == 2:")
    for j, i in enumerate([i for i in used if ctrl_of[i]]):
        w(f"        {'if' if j == 0 else 'elif'} m == {i}:")
        control(i, "t, x", "            ")
        w("            return NORM(u)")
    w("        return 0.0")
    # op 5: |y| of ``int(t)`` states, the rows of z (row length n + 3), into out[:int(t)]
    w("    elif op == 5:")
    w("        for j in range(TO_INT(t)):")
    if guarded:
        w("            try:")
        w(f"                y = OUT({T}z[j * {n + 3}:j * {n + 3} + {n}])")
        w("            except Exception:")
        w("                out[j] = math.nan")
        w("                continue")
    else:
        w(f"            y = OUT({T}z[j * {n + 3}:j * {n + 3} + {n}])")
    if kinds["OUT"][0] == "array":
        w(f"            if y.shape[0] != {lengths['OUT']}:")
        w("                out[j] = math.nan")
        w("                continue")
    _as_floats("y", kinds["OUT"], w, "            ")
    w("            out[j] = NORM(y)")
    w("        return 0.0")
    # op 6: max of |u| of mode m over the rows 1..int(t)-1 of z at the times out[j] (-inf if none)
    w("    elif op == 6:")
    w("        mx = -math.inf")
    for j, i in enumerate([i for i in used if ctrl_of[i]]):
        w(f"        {'if' if j == 0 else 'elif'} m == {i}:")
        w("            for j in range(1, TO_INT(t)):")
        control(i, f"out[j], z[j * {n + 3}:j * {n + 3} + {n}]", "                ")
        w("                v = NORM(u)")
        w("                if v > mx:")
        w("                    mx = v")
    w("        return mx")
    # op 4: the output at a sample into outp[:n_output], returns |y|
    w("    elif op == 4:")
    call("y", f"OUT({T}x)", FN_OUTPUT, "        ", False)
    w(f"        o4 = VIEW(outp, {lengths['OUT']})")
    if kinds["OUT"][0] == "array":
        w(f"        if y.shape[0] != {lengths['OUT']}:")
        w(f"            for k in range({lengths['OUT']}):")
        w("                o4[k] = math.nan")
        w("            return math.nan")
    _as_floats("y", kinds["OUT"], w, "        ")
    w("        for k in range(len(y)):")
    w("            o4[k] = y[k]")
    w("        return NORM(y)")
    # op 8: the norm of the output-sized vector at zp (a sampled supervisor's measurement, docs/sampled.md)
    w("    elif op == 8:")
    w(f"        return NORM(VIEW(zp, {lengths['OUT']}))")
    if held:
        # op 9: the control of mode m at (t, x) into outp[:len(u)] (a sampled supervisor holds it), returns |u|;
        # a result of another length, or an exception (guarded), returns the control's length code (< 0)
        w("    elif op == 9:")
        for j, i in enumerate(held):
            mu = lengths[f"CTRL_{i}"]
            w(f"        {'if' if j == 0 else 'elif'} m == {i}:")
            if guarded:
                w("            try:")
                w(f"                u = CTRL_{i}({T}t, x)")
                w("            except Exception:")
                w(f"                return {raised_code(FN_CONTROL)!r}")
            else:
                w(f"            u = CTRL_{i}({T}t, x)")
            if kinds[f"CTRL_{i}"][0] == "array":
                w(f"            if u.shape[0] != {mu}:")
                w(f"                return -(1.0 + {FN_CONTROL} + 4.0 * u.shape[0])")
            _as_floats("u", kinds[f"CTRL_{i}"], w, "            ")
            w(f"            o9 = VIEW(outp, {mu})")
            for k in range(mu):
                w(f"            o9[{k}] = u[{k}]")
            w("            return NORM(u)")
        w("        return 0.0")
    w("    else:")
    if has_dwell:
        call("T", f"float(DWELL({T}m, t))", 0, "        ", False, raised=DWELL_RAISED)
        w("        return T")
    else:
        w("        return 0.0")
    return "\n".join(L) + "\n"
