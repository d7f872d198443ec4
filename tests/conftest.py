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


def _png_size(path) -> tuple[int, int]:
    """(width, height) in pixels from a PNG's signature and IHDR chunk."""
    with open(path, "rb") as fh:
        head = fh.read(24)
    assert head[:8] == b"\x89PNG\r\n\x1a\n" and head[12:16] == b"IHDR", f"{path} is not a PNG"
    return int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")


@pytest.fixture(scope="session")
def png_size():
    """The function (width, height) of a PNG file, read from its header."""
    return _png_size
