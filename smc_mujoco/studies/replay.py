"""The replay of a proof's counterexample: the ODE run from its point, phase and plant, judged against its set.

:func:`smc_mujoco.theory.certify.certify` proves or falsifies without running an engine; a falsified set
carries its checked point (:attr:`~smc_mujoco.theory.certify.SetProof.counterexample`), and the caller that
wants to see it fail in a simulation replays it here (``certify`` prints the run's command, the soundness
study checks that the run leaves).
"""

from __future__ import annotations

import math

from smc_mujoco.servo.params import PARAM_NAMES
from smc_mujoco.servo.references import shifted
from smc_mujoco.servo.scenario import Scenario
from smc_mujoco.sim import engines
from smc_mujoco.sim.verdicts import set_verdict
from smc_mujoco.theory.counterexamples import Counterexample
from smc_mujoco.theory.enclosures import RefEnclosure, enclosure_of
from smc_mujoco.theory.sets import sets_for


def replay(
    scenario: Scenario, set_name: str, ce: Counterexample, *, duration: float = 2.0, source: str | None = None,
    ref: RefEnclosure | None = None,
) -> dict[str, object]:  # fmt: skip
    """Run the counterexample in the ODE from its own point and phase, and say whether the run leaves the set.

    The run starts at the point (e1, e2) of the face, which belongs to the set's closure, with the reference
    seen from the point's phase t (:func:`~smc_mujoco.servo.references.shifted`), at the point's plant. It is
    judged against the scenario's own set (for Theta: Theta of the scenario's e(0), passed on as ``theta_e0``).

    Args:
        scenario: the certified scenario.
        set_name: the set whose face failed.
        ce: the checked counterexample.
        duration: the replay's horizon, s.
        source: how the printed command names the design: ``--scenario NAME ...`` or ``--config FILE ...`` with
            the command line's overrides (default: ``--scenario`` with the scenario's name, k and gamma).
        ref: the enclosure the counterexample's phase refers to (default: the scenario's reference's).

    Returns:
        ``{"command", "left", "first_exit", "min_margin", "e0", "t0"}``: the command reproduces the run.
    """
    ref = ref if ref is not None else enclosure_of(scenario.reference)
    if not ref.periodic:  # a profile: the run cannot go past its end
        duration = min(duration, ref.domain[1] - ce.t)
        if not duration > 0:
            return {"command": "", "left": None, "first_exit": None, "min_margin": math.nan, "e0": [ce.e1, ce.e2],
                    "t0": ce.t, "why": "the counterexample lies at the profile's end: no run starts there"}  # fmt: skip
    plant = scenario.plant.replace(**{n: ce.plant[n] for n in PARAM_NAMES})
    e0 = (ce.e1, ce.e2)
    theta = scenario.theta_e0 if scenario.theta_e0 is not None else scenario.e0
    sc = scenario.replace(plant=plant, box=scenario.box, e0=e0, duration=duration, reference=shifted(ref.source, ce.t),
                          theta_e0=theta if scenario.case == "B" else None)  # fmt: skip
    traj = engines.simulate(sc, engine="ode", warn=False)
    st = next(s for s in sets_for(sc) if s.name == set_name)
    v = set_verdict(traj, st)
    if source is None:
        source = f"--scenario {scenario.name} --k {scenario.k!r}" + (
            f" --gamma {scenario.gamma!r}" if scenario.law != "sgn" else ""
        )
    params = " ".join(f"--param {n}={ce.plant[n]!r}" for n in PARAM_NAMES)
    start = f"--e0 {e0[0]!r},{e0[1]!r} --t0 {ce.t!r} --duration {duration!r} --dt {traj.dt!r}"
    if sc.theta_e0 is not None:
        start += f" --theta-e0 {sc.theta_e0[0]!r},{sc.theta_e0[1]!r}"
    if sc.implicit_period > 0.0:  # --param J moves the box's nominal J; the implicit law keeps the design's
        start += f" --law-inertia {sc.implicit_J!r}"
    cmd = f"smc-mujoco simulate {source} {params} {start}"
    return {"command": cmd, "left": not v["inside"], "first_exit": v["first_exit"], "min_margin": v["min_margin"],
            "e0": list(e0), "t0": ce.t}  # fmt: skip
