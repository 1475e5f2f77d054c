"""Suite-wide settings: deterministic property tests, and the slow-test rule kept visible.

Two sets: ``pytest -m "not slow"`` (the fast set, every module touched) and
``pytest -m slow`` (long end-to-end runs and training). A test that takes over
~10 s is marked ``@pytest.mark.slow``; the summary of a run names any unmarked
test over that, so a new slow test does not creep into the fast set unnoticed.
"""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, settings

# Hypothesis draws from a fixed seed and has no per-example deadline: a property test
# gives the same examples on every run and machine, and a loaded machine cannot fail it
# (the deadline and the too_slow check both measure wall-clock time). Explore new
# examples with ``pytest --hypothesis-profile explore``.
settings.register_profile("deterministic", derandomize=True, database=None, deadline=None,
                          print_blob=True, suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("explore", deadline=None, print_blob=True,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("deterministic")

# Single parameter cases that are slow while their siblings are fast (a whole test or file
# carries ``@pytest.mark.slow`` / ``pytestmark`` itself). Listed here, by node id, so that
# a test's parameter list stays its own file's business.
SLOW_CASES = frozenset({
    "tests/test_marl.py::test_train_then_eval_end_to_end[qmix]",  # QMIX's replay buffer
    # eight spawned workers, each importing the game afresh
    "tests/test_docs_snippets.py::test_python_block_runs_as_written[docs/integrations.md:273]",
})
COLLECTED: set[str] = set()  # every node id collected, before ``-m`` deselects any


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Mark the :data:`SLOW_CASES` slow (pytest applies ``-m`` after this hook)."""
    for item in items:
        COLLECTED.add(item.nodeid)
        if item.nodeid in SLOW_CASES:
            item.add_marker(pytest.mark.slow)


SLOW_S = 10.0  # the rule: a test over ~10 s (call time, at the machine's load) is marked slow
_unmarked_slow: list[tuple[str, float]] = []


def pytest_runtest_logreport(report: pytest.TestReport) -> None:
    """Note each unmarked test whose call took over :data:`SLOW_S` seconds."""
    if report.when == "call" and report.duration > SLOW_S and "slow" not in report.keywords:
        _unmarked_slow.append((report.nodeid, report.duration))


def pytest_terminal_summary(terminalreporter) -> None:  # noqa: ANN001 - pytest's own type
    """Name the unmarked slow tests (a note only: a test never fails by the clock)."""
    if _unmarked_slow:
        terminalreporter.section("tests over ~10 s without @pytest.mark.slow")
        for nodeid, seconds in sorted(_unmarked_slow, key=lambda x: -x[1]):
            terminalreporter.write_line(f"{seconds:7.1f} s  {nodeid}")
