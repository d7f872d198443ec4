"""One entry point for both engines: ``simulate(scenarios, engine="ode" | "mujoco", ...)``."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from .errors import require_choice
from .scenarios import Scenario
from .trajectory import Trajectory

ENGINES: tuple[str, ...] = ("ode", "mujoco")


def simulate(scenarios: Scenario | Sequence[Scenario], *, engine: str = "ode", **options: Any) -> Trajectory:
    """Simulate with the named engine; ``options`` are those of :func:`smc_mujoco.ode.simulate`."""
    require_choice("engine", engine, ENGINES)
    if engine == "ode":
        from .ode import simulate as run
    else:
        from .mujoco_engine import simulate as run
    return run(scenarios, **options)
