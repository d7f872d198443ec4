"""Shared test settings: no rerun analytics or prompts; deterministic hypothesis runs in CI."""

from __future__ import annotations

import os

import pytest
from hypothesis import settings

# CI draws the same examples every run (a failure there reproduces); locally each run explores anew
settings.register_profile("ci", derandomize=True, deadline=None)
if os.environ.get("CI"):
    settings.load_profile("ci")

os.environ.setdefault("CI", "1")  # the rerun binary: no analytics, no prompts
os.environ.setdefault("RERUN_TELEMETRY", "false")


@pytest.fixture(scope="session")
def quick_runs():
    """The quick ledger runs, ODE only, the box's vertices and 2 random samples (a few seconds, once per session)."""
    from smc_mujoco.studies.ledger import runs

    return runs.collect_runs(quick=True, n_samples=2, engines=("ode",))


@pytest.fixture(scope="session")
def quick_report(quick_runs):
    """The ledger of :func:`quick_runs` (proofs on, readings off, as ``paper --quick`` builds it)."""
    from smc_mujoco.studies.ledger import report

    return report.ledger(quick_runs)
