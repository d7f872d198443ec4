"""Shared test settings: no rerun analytics or prompts, deterministic hypothesis runs."""

from __future__ import annotations

import os

os.environ.setdefault("CI", "1")
os.environ.setdefault("RERUN_TELEMETRY", "false")
