"""smc-mujoco: invariant sets of sliding-mode control, checked on a MuJoCo servo and an analytic ODE.

The package follows the data flow, each folder importing only the ones before it and the root
modules (:mod:`smc_mujoco.files`, :mod:`smc_mujoco.progress`, :mod:`smc_mujoco.errors`):

- :mod:`smc_mujoco.servo`: the plant and the laws (Table 1 and the box, Eq. 27 friction, Eq. 29
  reference, Eq. 3/13/14 control laws) and the scenario that names one closed-loop run;
- :mod:`smc_mujoco.theory`: the gain design (Eq. 6, 16-20, App. A/B), the sets Θ, Γ, Δδ, Ω and the
  checks of their invariance;
- :mod:`smc_mujoco.sim`: experiment files, the step rule, the two engines (ODE and MuJoCo), their trajectories
  and the trajectories' verdicts against the sets, and a measured bench in both engines
  (:mod:`smc_mujoco.sim.bench`);
- :mod:`smc_mujoco.studies`: engine comparison, Monte Carlo over the box, the paper's claims ledger, the
  identification of a bench's friction from measured logs (:mod:`smc_mujoco.studies.identify`);
- :mod:`smc_mujoco.outputs`: recordings (rerun), figures, report.html, the viewer, the paper run;
- :mod:`smc_mujoco.cli` and :mod:`smc_mujoco.commands`: the command line.

The names below are the public API, loaded on first use (importing the package does no work)::

    from smc_mujoco import SCENARIOS, simulate, sets_for

    sc = SCENARIOS["A-origin"].replace(k=45.0)
    traj = simulate(sc, engine="ode")
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

#: Public name -> module that defines it.
_API: dict[str, str] = {
    "ServoParams": "smc_mujoco.servo.params",
    "UncertaintyBox": "smc_mujoco.servo.params",
    "NOMINAL": "smc_mujoco.servo.params",
    "Design": "smc_mujoco.theory.design",
    "design_case": "smc_mujoco.theory.design",
    "gain_check": "smc_mujoco.theory.design",
    "ErrorSet": "smc_mujoco.theory.sets",
    "sets_for": "smc_mujoco.theory.sets",
    "set_verdict": "smc_mujoco.sim.verdicts",
    "check_invariance": "smc_mujoco.theory.invariance",
    "Scenario": "smc_mujoco.servo.scenario",
    "SCENARIOS": "smc_mujoco.servo.scenario",
    "get_scenario": "smc_mujoco.servo.scenario",
    "Trajectory": "smc_mujoco.sim.trajectory",
    "simulate": "smc_mujoco.sim.engines",
    "summary": "smc_mujoco.sim.metrics",
    "compare": "smc_mujoco.studies.compare",
    "run_montecarlo": "smc_mujoco.studies.montecarlo",
    "run_paper": "smc_mujoco.outputs.paper",
    "write_recording": "smc_mujoco.outputs.recording",
    "write_paper_figures": "smc_mujoco.outputs.figures",
    "BenchSpec": "smc_mujoco.sim.bench.spec",
    "BenchPlant": "smc_mujoco.sim.bench.plant",
    "MeasuredLog": "smc_mujoco.sim.bench.logs",
    "read_logs": "smc_mujoco.sim.bench.logs",
    "run_identification": "smc_mujoco.studies.identify.study",
    "UsageError": "smc_mujoco.errors",
    "SimulationError": "smc_mujoco.errors",
}

__all__ = sorted(_API)


def __getattr__(name: str) -> Any:
    module = _API.get(name)
    if module is None:
        raise AttributeError(f"module 'smc_mujoco' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *__all__])
