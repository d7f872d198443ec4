"""Shared test settings: no rerun analytics or prompts; deterministic hypothesis runs in CI."""

from __future__ import annotations

import os

from hypothesis import settings

# CI draws the same examples every run (a failure there reproduces); locally each run explores anew
settings.register_profile("ci", derandomize=True, deadline=None)
if os.environ.get("CI"):
    settings.load_profile("ci")

os.environ.setdefault("CI", "1")  # the rerun binary: no analytics, no prompts
os.environ.setdefault("RERUN_TELEMETRY", "false")
