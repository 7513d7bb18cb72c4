"""Shared fixtures: the engines every reliability test runs on, and the hypothesis profile."""

from __future__ import annotations

import os

import pytest
from hypothesis import HealthCheck, Phase, settings

#: every engine the reliability tests (docs/testing.md) are parametrised over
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
# The mutation-testing run only (`make mutation`, docs/testing.md; selected by
# `--hypothesis-profile=mutation` in [tool.mutmut]): no shrinking, and at most
# MUTATION_MAX_EXAMPLES examples per property, also where a test asks for more with
# @settings(max_examples=...) (see pytest_collection_modifyitems below).
MUTATION_MAX_EXAMPLES = 200
settings.register_profile(
    "mutation",
    settings.get_profile("ci"),
    max_examples=MUTATION_MAX_EXAMPLES,
    phases=(Phase.explicit, Phase.reuse, Phase.generate, Phase.target),
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


def _current_profile() -> str | None:
    get = getattr(settings, "get_current_profile_name", None)
    return get() if get is not None else os.environ.get("HYPOTHESIS_PROFILE")


def pytest_collection_modifyitems(session, config, items):
    """Under the "mutation" profile only: cap explicit ``max_examples`` of the collected modules.

    An explicit ``@settings(max_examples=N)`` wins over any profile, so the cap is applied to the
    settings hypothesis keeps on each given-wrapped function of the test modules.  Under every
    other profile (the default "ci" included) this does nothing.
    """
    if _current_profile() != "mutation":
        return
    for module in {item.module for item in items if getattr(item, "module", None) is not None}:
        for obj in vars(module).values():
            s = getattr(obj, "_hypothesis_internal_use_settings", None)
            if isinstance(s, settings) and s.max_examples > MUTATION_MAX_EXAMPLES:
                obj._hypothesis_internal_use_settings = settings(
                    s, max_examples=MUTATION_MAX_EXAMPLES, phases=settings.default.phases
                )


@pytest.fixture(params=ENGINES)
def engine(request) -> str:
    """The engine under test (``"scipy"`` or ``"numba"``)."""
    return request.param


@pytest.fixture(scope="session")
def report_files(tmp_path_factory):
    """The HTML reports of the short scenarios of tests/report_fixtures.py, written once per session."""
    from report_fixtures import write_reports

    return write_reports(tmp_path_factory.mktemp("reports"))
