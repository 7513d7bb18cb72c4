"""The registry of case studies (``supervisory.cases.CASES``): one place for a case's names and defaults."""

from __future__ import annotations

import numpy as np
import pytest

import supervisory as sv
from supervisory.cases import CASES, get_case
from supervisory.cases import lorenz as L
from supervisory.cases import pendulum as P


def test_registry_lists_the_two_case_studies_in_cli_order():
    assert list(CASES) == ["lorenz", "pendulum"]
    from supervisory.app import cli

    assert cli.CASES == ("lorenz", "pendulum")


def test_registry_entries_are_the_case_modules_defaults():
    lo, pe = get_case("lorenz"), get_case("pendulum")
    assert lo.module is L and pe.module is P
    assert np.array_equal(lo.x0, L.initial_state("ic7")) and pe.x0 == P.X0
    assert (lo.entry_ratio, pe.entry_ratio) == (L.DEFAULT_ENTRY_RATIO, P.DEFAULT_ENTRY_RATIO)
    assert (lo.dwell, pe.dwell) == (None, P.T_MIN)
    assert (lo.rtol, lo.atol, pe.rtol, pe.atol) == (L.RTOL, L.ATOL, P.RTOL, P.ATOL)
    assert set(lo.params) == set(L.PARAMS) and pe.params == ("omega", "amplitude", "frequency")
    assert lo.levels == L.LEVELS and pe.interval_modes == P.INTERVAL_MODES
    assert list(lo.labels) == ["cancellation", "linear", "no_control", "supervisory"]
    assert set(pe.labels) == set(P.pendulum_supervisors())
    for case in CASES.values():
        assert isinstance(case.system(), sv.SwitchedSystem)
        assert set(case.labels) == set(case.supervisors(case.entry_ratio))
        assert case.partition(case.entry_ratio).levels[1:] == case.levels


def test_lorenz_mode_labels_are_the_controller_labels():
    system = L.lorenz_system()
    assert {k: m.name for k, m in system.modes.items()} == {k: v for k, v in L.CONTROLLER_LABELS.items()
                                                             if k in system.modes}


def test_unknown_case_is_a_config_error():
    with pytest.raises(sv.ConfigError, match="unknown case 'duffing'"):
        get_case("duffing")
