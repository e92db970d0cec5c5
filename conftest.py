"""Repository-wide pytest hooks.

With ``GOEFORMAL_NO_SKIPS=1`` (set by ``.ci/run``) a skipped test or test module counts as a
failure. CI installs every extra, so a skip there can only mean that a cross-check against
a peer (pomegranate, nashpy, pygambit, dask, matplotlib) silently did not run, which would
let the suite pass without the evidence it exists for. Locally, with fewer extras
installed, the same tests skip as usual.
"""

from __future__ import annotations

import os

import pytest

NO_SKIPS = os.environ.get("GOEFORMAL_NO_SKIPS") == "1"


def _fail_skip(report) -> None:
    if NO_SKIPS and report.skipped:
        report.outcome = "failed"
        report.longrepr = f"skipped, but GOEFORMAL_NO_SKIPS=1 forbids skips: {report.longrepr}"


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    _fail_skip(outcome.get_result())


@pytest.hookimpl(hookwrapper=True)
def pytest_make_collect_report(collector):
    outcome = yield
    _fail_skip(outcome.get_result())
