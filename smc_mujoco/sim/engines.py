"""One entry point for both engines: ``simulate(scenarios, engine="ode" | "mujoco", ...)``."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from smc_mujoco.errors import require_choice
from smc_mujoco.sim.scenario import Scenario
from smc_mujoco.sim.trajectory import Trajectory

ENGINES: tuple[str, ...] = ("ode", "mujoco")


def simulate(scenarios: Scenario | Sequence[Scenario], *, engine: str = "ode", **options: Any) -> Trajectory:
    """Simulate with the named engine; ``options`` are those of :func:`smc_mujoco.sim.ode.simulate`."""
    require_choice("engine", engine, ENGINES)
    if engine == "ode":
        from smc_mujoco.sim.ode import simulate as run
    else:
        from smc_mujoco.sim.mujoco.engine import simulate as run
    return run(scenarios, **options)
