"""The sweep of extremes, run once per test session (about 10 s) and shared by its tests."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def sweep_rows():
    from harness.stability.cases import run_cases

    return run_cases()
