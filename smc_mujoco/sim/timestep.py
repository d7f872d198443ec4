"""Step-size rules shared by both engines.

Classical RK4 applied to ``y' = -L y`` is stable for ``h L < 2.785`` (the real-axis end of
its stability region). Under a smooth law the closed loop has such a fast mode: near s = 0,
``s' ~ -(1/J) du/ds s`` with ``L = 2 k gamma / (pi J)`` for atan (``k gamma / J`` for sat and
tanh). The bound is taken at the smallest J of the scenario's uncertainty box.

Default step (continuous controller): ``h = 1 / L`` for smooth laws, a factor 2.8 inside the
bound. Against a 2.5e-6 s reference on A-origin, A-edge-neg and C-1 it changes max |e1| and
the tail maxima by < 1e-6 relative, max |e2| by < 2e-5 and TV(u) by < 1e-3 (h L = 0.5 gives
3e-8, 1e-5 and 9e-4 at twice the cost; ``scripts/bench.py`` re-measures it). For sgn, whose
loop has no such bound, 1e-5 s. In both cases the step is then shortened so that a whole
number of steps spans the horizon (and one controller period, for a sampled controller).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from smc_mujoco.errors import UsageError, require_positive
from smc_mujoco.servo.control import SGN, loop_gain
from smc_mujoco.servo.scenario import Scenario

RK4_STABILITY = 2.785
DEFAULT_HL = 1.0
SGN_DT = 1e-5


def max_loop_gain(sc: Scenario) -> float:
    """Largest loop gain L of the scenario over its box (smallest J), 1/s; inf for sgn."""
    J_min = min(sc.box.lower("J"), sc.plant.J)
    return loop_gain(sc.law_id, sc.k, sc.gamma, J_min)


def stable_dt_limit(sc: Scenario) -> float:
    """Largest RK4 step that keeps the closed loop's fast mode stable, s (inf when none)."""
    if sc.sample_rate is not None or sc.law_id == SGN:
        return math.inf
    return RK4_STABILITY / max_loop_gain(sc)


def default_dt(sc: Scenario) -> float:
    """The rule above before rounding to the horizon, s."""
    if sc.law_id == SGN:
        return SGN_DT
    return DEFAULT_HL / max_loop_gain(sc)


def choose_dt(
    scenarios: Sequence[Scenario], dt: float | None = None, duration: float | None = None
) -> tuple[float, int]:
    """Common step and step count for a batch of scenarios.

    Args:
        scenarios: the batch (all share one step and horizon).
        dt: requested step, s, or None for the default rule.
        duration: horizon, s, or None for the scenarios' own (which must then agree).

    Returns:
        ``(dt, n_steps)`` with ``dt * n_steps == duration`` up to rounding.

    Raises:
        UsageError: a step that is not positive, longer than the horizon or a controller
            period, or that breaks the RK4 bound for any scenario in the batch.
    """
    if not scenarios:
        raise UsageError("no scenarios to simulate; give at least one")
    if duration is None:
        durations = {sc.duration for sc in scenarios}
        if len(durations) != 1:
            raise UsageError(f"duration differs across the batch ({sorted(durations)}); give one duration")
        duration = durations.pop()
    duration = require_positive("duration", duration)
    periods = {1.0 / sc.sample_rate for sc in scenarios if sc.sample_rate is not None}
    if len(periods) > 1:
        raise UsageError(f"sample_rate differs across the batch ({sorted(1 / p for p in periods)} Hz); use one rate")
    if dt is None:
        h = min(default_dt(sc) for sc in scenarios)
    else:
        h = require_positive("dt", dt)
        for sc in scenarios:
            limit = stable_dt_limit(sc)
            if h >= limit:
                raise UsageError(
                    f"dt={dt!r} is unstable for {sc.name} ({sc.law}, k={sc.k:g}, gamma={sc.gamma:g}): RK4 needs "
                    f"dt < {limit:.4g} s = {RK4_STABILITY} / L, L = {max_loop_gain(sc):.4g} 1/s at J = "
                    f"{min(sc.box.lower('J'), sc.plant.J):.4g}"
                )
    if h > duration:
        raise UsageError(f"dt={h!r} is longer than the horizon duration={duration!r}")
    if periods:
        period = periods.pop()
        if dt is not None and h > period * (1 + 1e-12):  # the rule's own step shrinks to one per period
            raise UsageError(f"dt={h!r} is longer than the controller period {period!r} s (1 / sample_rate)")
        h = period / math.ceil(period / h - 1e-9)
    n_steps = math.ceil(duration / h - 1e-9)
    if dt is None or periods:
        h = duration / n_steps
    return h, n_steps


def stick_band(scenarios: Sequence[Scenario], h: float, requested: float | None = None) -> NDArray[np.float64]:
    """Half-width of each plant's Karnopp stick band, rad/s, (N,) (both engines use this rule).

    ``requested`` for every plant when given (finite, > 0); otherwise, per plant,
    ``max(vs / 10, 4 h a_max)`` with ``a_max = (k + Fs + |T_L|) / (0.8 J)``, wide enough that
    one step cannot jump across it. Per plant, so a plant's run does not depend on its batch.
    """
    if requested is not None:
        band = float(requested)
        if not (math.isfinite(band) and band > 0):
            raise UsageError(f"stick_band={requested!r} must be a finite number > 0")
        return np.full(len(scenarios), band)
    return np.array(
        [
            max(sc.plant.vs / 10.0, 4.0 * h * (sc.k + sc.plant.Fs + abs(sc.plant.TL)) / (0.8 * sc.plant.J))
            for sc in scenarios
        ]
    )
