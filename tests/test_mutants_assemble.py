"""Kill the survivors of ``make mutation`` in ``engine/assemble.py`` (docs/testing.md run 5).

References: the count of the switch times handed in (``n_switches`` when the engine passes none), and
the documented result layout (``supervisory.core.result``: the sampled output ``y`` is a float array).
"""

from __future__ import annotations

import numpy as np

import supervisory as sv
from supervisory.engine.assemble import _output_row, metrics_from
from supervisory.engine.problem import prepare


def _decay(t, x, d):
    return -1.0 * x


def _problem(output):
    sysm = sv.SwitchedSystem({"decay": sv.Mode(_decay)}, output=output, n_state=1)
    return prepare(sysm, sv.FixedMode("decay"), [1.0], (0.0, 1.0), {})


def test_n_switches_defaults_to_the_number_of_switch_times():
    """Without ``n_switches`` the metric is the number of switch times; a count passed in wins.

    Kills: ``st.shape[0] if n_switches is None else n_switches`` → ``… if (n_switches is None) and False …``
    (``float(None)``) and → ``st.shape[1]`` (a 1-D array has no second axis).
    """
    P = _problem(lambda x: x.copy())
    t_sw = [0.25, 0.5, 0.875]
    m = metrics_from(P, (1.0, 2.0, 3.0), 1.0, 0.0, t_sw, None, 1.0)
    assert m["n_switches"] == float(len(t_sw)) == 3.0
    assert m["min_gap"] == 0.25
    assert metrics_from(P, (1.0, 2.0, 3.0), 1.0, 0.0, [], None, 1.0)["n_switches"] == 0.0
    assert metrics_from(P, (1.0, 2.0, 3.0), 1.0, 0.0, t_sw, None, 1.0, 7)["n_switches"] == 7.0


def _int_output(x):
    """An integer-valued output (a quantiser): Python ints, not floats."""
    return [int(np.rint(4 * x[0])), 1]


def test_an_integer_valued_output_gives_float_samples():
    """``y`` (and ``s``) of the result are float arrays even when the output returns integers (a list of
    Python ints: the scipy engine, whose samples ``_output_row`` evaluates; the numba engine compiles
    the output and asks for a float array or a tuple).

    Kills: ``np.asarray(P.system.output(x), dtype=float)`` → ``dtype=None`` / no dtype in ``_output_row``
    (the samples would keep the output's integer dtype).
    """
    P = _problem(_int_output)
    row = _output_row(P, np.array([0.6]))
    assert row.dtype == np.float64
    np.testing.assert_array_equal(row, [2.0, 1.0])
    sysm = sv.SwitchedSystem({"decay": sv.Mode(_decay)}, output=_int_output, n_state=1)
    res = sv.simulate(sysm, sv.FixedMode("decay"), [1.0], (0.0, 1.0), engine="scipy", n_samples=5)
    assert res.y.dtype == np.float64 and res.s.dtype == np.float64
    ref = np.array([[np.rint(4 * np.exp(-t)), 1] for t in res.t], float)
    np.testing.assert_array_equal(res.y, ref)
