"""One entry point for both engines: ``simulate(scenarios, engine="ode" | "mujoco", ...)``."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from smc_mujoco.errors import UsageError, require_choice
from smc_mujoco.servo.names import CALLBACK_KINDS
from smc_mujoco.servo.scenario import Scenario
from smc_mujoco.sim.trajectory import Trajectory

ENGINES: tuple[str, ...] = ("ode", "mujoco")
#: The controllers the MuJoCo engines run (as :data:`smc_mujoco.sim.mujoco.engine.CONTROLLERS`).
CONTROLLERS: tuple[str, ...] = ("python", "c")


def simulate(  # noqa: PLR0913 - public entry point, one keyword-only option per flag of its command (see CONTRIBUTING.md)
    scenarios: Scenario | Sequence[Scenario],
    *,
    engine: str = "ode",
    friction: str = "callback",
    dt: float | None = None,
    duration: float | None = None,
    stride: int = 1,
    tail_from: float = 1.0,
    stick_band: float | None = None,
    progress: Callable[[float], None] | None = None,
    model_path: str | Path | None = None,
    callbacks: str = "auto",
    from_model: bool = False,
    warn: bool = True,
    variant=None,
    controller: str = "python",
    cc: str | None = None,
) -> Trajectory:
    """Simulate a batch of closed loops with the named engine.

    Each condition of the theory a scenario does not meet (a gain below its condition, u_max < k, e(0)
    outside the start set, a hold period not proved) is issued as a
    :class:`~smc_mujoco.theory.caveats.DesignWarning` first, once per message (``warn=False``: none; the
    studies that run many plants of one design warn once themselves).

    Args:
        scenarios: one scenario or a batch (the leading axis of the result, in this order).
        engine: ``"ode"`` (:func:`smc_mujoco.sim.ode.simulate`) or ``"mujoco"``
            (:func:`smc_mujoco.sim.mujoco.engine.simulate`).
        friction: friction mode (:data:`smc_mujoco.servo.names.FRICTION_MODES`; the ODE engine offers
            ``callback`` and ``karnopp``).
        dt: step, s; None for the rule of :mod:`smc_mujoco.sim.timestep`.
        duration: horizon, s; None for the scenarios' own.
        stride: record every ``stride``-th step (statistics still use every step).
        tail_from: start of the tail window of the ``tail_*`` statistics, s.
        stick_band: Karnopp band half-width, rad/s; None for each plant's own.
        progress: called with the fraction done after each chunk of steps.
        model_path: servo MJCF file (MuJoCo only); None for the shipped ``models/servo.xml``.
        callbacks: how MuJoCo runs its callbacks, one of :data:`CALLBACK_KINDS` (the ODE engine has none
            and ignores it).
        from_model: MuJoCo keeps the model file's own bodies, inertias, armature and gear (the scenarios'
            plants must be the file's, as an experiment with ``from_model = true`` makes them); the ODE
            engine has no model file and refuses it.
        warn: issue the theory's warnings for the scenarios (see above).
        variant: a plant variant (:class:`~smc_mujoco.sim.variants.variant.Variant`: motor lag, gear, shaft,
            gravity arm, sensors, LuGre, super-twisting) to run the scenarios under, one plant after another
            (:mod:`smc_mujoco.sim.variants`); None: the servo of Eq. 26. A variant takes Eq. 27 friction (its
            own ``friction`` field picks LuGre), no model file and no progress.
        controller: ``"python"`` (the project's compiled law) or ``"c"`` (the design's exported C code,
            compiled at run time, in MuJoCo's control callback: the mujoco engine only, one plant).
        cc: the C compiler for ``controller="c"`` (None: ``$CC``, else ``cc`` or ``gcc`` from PATH).

    Returns:
        the :class:`Trajectory` of the batch.

    Raises:
        UsageError: an unknown engine or callback kind, a model file for the ODE engine, or the
            engine's own bad options.
        SimulationError: the engine's (divergence, a MuJoCo simulation already running).
    """
    _check_choices(engine, callbacks, controller)
    c_options = {"controller": controller, "cc": cc} if controller == "c" else {}
    if warn:
        _warn_designs([scenarios] if isinstance(scenarios, Scenario) else list(scenarios))
    if variant is not None:
        return _simulate_variant(scenarios, variant, engine=engine, friction=friction, dt=dt, duration=duration,
                                 stride=stride, tail_from=tail_from, model_path=model_path, from_model=from_model,
                                 callbacks=callbacks, **c_options)
    common = dict(
        friction=friction, dt=dt, duration=duration, stride=stride, tail_from=tail_from, stick_band=stick_band,
        progress=progress,
    )  # fmt: skip
    run, model_options = _engine(engine, model_path=model_path, callbacks=callbacks, from_model=from_model)
    # a state that overflows is checked where it matters: every engine refuses a non-finite state
    # (SimulationError, with the time and step), so numpy's warnings on the way there say nothing more
    with np.errstate(over="ignore", invalid="ignore"):
        return run(scenarios, **common, **model_options, **c_options)


def _check_choices(engine: str, callbacks: str, controller: str) -> None:
    """Refuse an unknown engine, callback kind or controller, and the C controller outside MuJoCo."""
    require_choice("engine", engine, ENGINES)
    require_choice("callbacks", callbacks, CALLBACK_KINDS)
    require_choice("controller", controller, CONTROLLERS)
    if controller == "c" and engine != "mujoco":
        raise UsageError("--controller c runs in MuJoCo's control callback; give --engine mujoco (or both)")


def _engine(engine: str, *, model_path: str | Path | None, callbacks: str, from_model: bool):
    """``(simulate, options)``: the engine's simulate and the model options it takes (the ODE takes none and
    refuses a model file or ``from_model``)."""
    if engine == "ode":
        if model_path is not None:
            raise UsageError(f"model_path={str(model_path)!r} applies to the mujoco engine only (the ODE has none)")
        if from_model:
            raise UsageError("from_model=True applies to the mujoco engine only (the ODE has no model file)")
        from smc_mujoco.sim.ode import simulate as run

        return run, {}
    from smc_mujoco.sim.mujoco.engine import simulate as run

    return run, {"model_path": model_path, "callbacks": callbacks, "from_model": from_model}


def _warn_designs(batch: list[Scenario]) -> None:
    """The theory's warnings of every scenario of the batch, each message once."""
    import warnings

    from smc_mujoco.theory.caveats import DesignWarning, design_messages

    seen: set[str] = set()
    for sc in batch:
        for m in design_messages(sc):
            if m not in seen:
                seen.add(m)
                warnings.warn(m, DesignWarning, stacklevel=3)


def _simulate_variant(scenarios, variant, *, engine: str, friction: str, model_path, from_model, callbacks: str,
                      **options) -> Trajectory:  # fmt: skip
    """The scenarios under ``variant`` in the variant engines (the ODE's in batches of plants on one grid, MuJoCo's
    one plant after another); ``options`` (the step, horizon, stride, tail start and the C controller's) go to the
    variant engine as they are, and ``callbacks`` to MuJoCo's (the ODE has none)."""
    if friction != "callback":
        raise UsageError(f"friction={friction!r} with a variant: a variant takes Eq. 27 (its friction field: lugre)")
    if model_path is not None or from_model:
        raise UsageError("a variant builds its own MuJoCo model; give no model file or from_model with it")
    if engine == "ode":
        from smc_mujoco.sim.variants.ode import simulate as run_variant
    else:
        from smc_mujoco.sim.variants.mujoco import simulate as run_variant

        options["callbacks"] = callbacks
    with np.errstate(over="ignore", invalid="ignore"):
        return run_variant(scenarios, variant, **options)
