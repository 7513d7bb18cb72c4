"""Shared fixtures: the engines every reliability test runs on, and the hypothesis profile."""

from __future__ import annotations

import os

import pytest
from hypothesis import HealthCheck, settings

#: every engine the reliability tests (issue 5) are parametrised over
ENGINES = ("scipy", "numba")

# Deterministic profile for CI: derandomized, no deadline (the first numba call compiles), no database.
settings.register_profile(
    "ci",
    derandomize=True,
    deadline=None,
    database=None,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
settings.register_profile("dev", settings.get_profile("ci"), max_examples=50)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


@pytest.fixture(params=ENGINES)
def engine(request) -> str:
    """The engine under test (``"scipy"`` or ``"numba"``)."""
    return request.param
