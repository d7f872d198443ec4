"""The runs of a design's ledger (``smc-mujoco check``): one scenario at its nominal plant in both engines
and over its box in the ODE.

:func:`collect_design_runs` returns the :class:`DesignRuns` that
:mod:`smc_mujoco.studies.ledger.design_claims` turns into claims.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, NamedTuple

from smc_mujoco.servo.params import ServoParams
from smc_mujoco.servo.references import PaperReference, SineReference
from smc_mujoco.servo.scenario import Scenario
from smc_mujoco.sim.trajectory import Trajectory
from smc_mujoco.studies.ledger.runs import BoxBatch
from smc_mujoco.studies.ledger.tolerances import BOX_SAMPLE_DT
from smc_mujoco.theory.sets import EXIT_TOL

#: The engines agree: max|e1_MuJoCo - e1_ODE| relative to max|e1_ODE| (rounding of two RK4 codes).
AGREE_RTOL = 1e-9
#: Engine columns of a design's ledger.
DESIGN_ENGINES: tuple[str, ...] = ("ode", "mujoco/callback")


def reference_period(sc: Scenario) -> float | None:
    """The period of the scenario's reference, s: 1 for Eq. 29, 1 / frequency for a sine, None for a profile."""
    if isinstance(sc.reference, PaperReference):
        from smc_mujoco.servo.reference import PERIOD

        return PERIOD
    if isinstance(sc.reference, SineReference):
        return 1.0 / sc.reference.frequency
    return None


@dataclass(frozen=True)
class DesignRuns:
    """The simulations a design's claims are evaluated on (see :func:`collect_design_runs`).

    Attributes:
        scenario: the design's nominal scenario.
        nominal: engine label -> its single-plant trajectory.
        not_run: engine label -> why the column did not run.
        box: the ODE batch over the box (row 0: the nominal plant), or None.
        box_plants: the box's vertices, then its samples.
        n_vertices: how many of ``box_plants`` are vertices.
        period: the reference's period, s (None for a profile).
        settings: the run's settings as written into report.json.
        timings: stage -> wall-clock seconds.
        engines: the engine columns: :data:`DESIGN_ENGINES`, and ``mujoco/FRICTION`` for ``check --friction``.
        variant: the plant variant every run took (None: the servo of Eq. 26).
    """

    scenario: Scenario
    nominal: dict[str, Trajectory]
    not_run: dict[str, str]
    box: BoxBatch | None
    box_plants: list[ServoParams]
    n_vertices: int
    period: float | None
    settings: dict[str, Any]
    timings: dict[str, float] = field(default_factory=dict)
    engines: tuple[str, ...] = DESIGN_ENGINES
    variant: Any = None


def _aligned_dt(h0: float, period: float | None, sample_dt: float) -> tuple[float, int]:
    """A step no longer than ``h0`` and a stride whose recorded samples divide the period exactly."""
    stride = max(1, round(sample_dt / h0))
    if period is None:
        return h0, stride
    m = math.ceil(period / (h0 * stride) - 1e-9) * stride
    return period / m, stride


class _Out(NamedTuple):
    """Where :func:`collect_design_runs`'s runs go: label -> trajectory, label -> why not run, stage -> seconds,
    and the progress line printer."""

    nominal: dict[str, Trajectory]
    not_run: dict[str, str]
    timings: dict[str, float]
    say: Callable[[str], None]


def _ode_nominal(sc: Scenario, run: dict[str, Any], variant: Any, out: _Out) -> None:
    """The ODE column at the nominal plant (``run``: dt, tail_from, warn)."""
    from smc_mujoco.sim import engines

    t0 = time.perf_counter()
    out.nominal["ode"] = engines.simulate(sc, engine="ode", variant=variant, **run)
    out.timings["ode nominal"] = time.perf_counter() - t0
    out.say(f"ode: {sc.name}, {sc.duration:g} s, dt = {run['dt']:.3g} s, {out.timings['ode nominal']:.1f} s")


def _mujoco_options(model_path: str | None, from_model: bool, variant: Any, controller: str, cc: str | None) -> dict:
    """The MuJoCo columns' engine options: the model file (not with a variant), the variant, the C law."""
    options: dict[str, Any] = {"model_path": model_path} if model_path and variant is None else {}
    if from_model and variant is None:
        options["from_model"] = True
    if variant is not None:
        options["variant"] = variant
    if controller == "c":
        options.update(controller="c", cc=cc)
    return options


def _mujoco_columns(sc: Scenario, options: dict[str, Any], modes: tuple[str, ...], out: _Out) -> None:
    """One MuJoCo column per friction mode at the nominal plant; a column that cannot run says why."""
    from smc_mujoco.errors import SimulationError, UsageError
    from smc_mujoco.sim import engines

    for mode in modes:
        lab, t0 = f"mujoco/{mode}", time.perf_counter()
        try:
            out.nominal[lab] = engines.simulate(sc, engine="mujoco", friction=mode, **options)
        except (UsageError, SimulationError) as exc:
            out.not_run[lab] = f"{type(exc).__name__}: {exc}"
        out.timings[lab] = time.perf_counter() - t0
        out.say(f"{lab}: {out.timings[lab]:.1f} s")


def _box_batch(rows: list[Scenario], run: dict[str, Any], out: _Out) -> BoxBatch:
    """The ODE batch over the box: the nominal plant first, then the vertices and samples."""
    from smc_mujoco.sim import engines

    t0 = time.perf_counter()
    tr = engines.simulate(rows, engine="ode", **run)
    batch = BoxBatch("box", tuple(rows), tr, (-1, *range(len(rows) - 1)))
    out.timings["ode box"] = time.perf_counter() - t0
    out.say(f"ode box: {len(rows)} runs x {rows[0].duration:g} s, {out.timings['ode box']:.1f} s")
    return batch


def _variant_settings(variant: Any) -> dict[str, Any]:
    """The variant's fields that differ from the paper's plant."""
    import dataclasses

    from smc_mujoco.sim.variants.variant import Variant

    paper = Variant()
    return {f.name: getattr(variant, f.name) for f in dataclasses.fields(Variant)
            if getattr(variant, f.name) != getattr(paper, f.name)}  # fmt: skip


@dataclass(frozen=True)
class MujocoColumns:
    """How a design's MuJoCo columns run.

    Attributes:
        run: run them (False: each says "not requested").
        model_path: MuJoCo model file (None: the project's).
        from_model: MuJoCo keeps the model file's own physics.
        friction: a MuJoCo friction mode besides ``callback`` whose column is added (``mujoco/FRICTION``): the
            claims then also hold the design to MuJoCo with that friction.
        controller: the columns' controller, ``"python"`` or ``"c"`` (the design's exported C code, compiled and
            run in MuJoCo's control callback; the ODE column and the box stay the Python law, so the engines'
            agreement claim compares the two).
        cc: the C compiler for ``controller="c"`` (None: ``$CC``, else ``cc`` or ``gcc``).
    """

    run: bool = True
    model_path: str | None = None
    from_model: bool = False
    friction: str = "callback"
    controller: str = "python"
    cc: str | None = None


def collect_design_runs(
    sc: Scenario, *, n_samples: int = 16, seed: int = 0, dt: float | None = None, tail_from: float = 1.0,
    progress: Callable[[str], None] | None = None, variant=None, mujoco: MujocoColumns = MujocoColumns(),
) -> DesignRuns:  # fmt: skip
    """Simulate the design at its nominal plant in both engines and over its box in the ODE.

    Args:
        sc: the design's scenario (its box, reference, horizon).
        n_samples: random box samples besides the vertices.
        seed: seed of the box samples.
        dt: the step of every run, s; None: the RK4 rule over the box, shortened so that whole periods of the
            reference fall on recorded samples.
        tail_from: start of the tail window, s.
        progress: called with one line per stage.
        variant: a plant variant every run takes (the [variant] table; None: the servo of Eq. 26).
        mujoco: how the MuJoCo columns run (:class:`MujocoColumns`: whether, the model file, a second friction
            mode, the controller).
    """
    from smc_mujoco.sim.timestep import choose_dt

    model_path, from_model, friction, controller = (mujoco.model_path, mujoco.from_model, mujoco.friction,
                                                    mujoco.controller)  # fmt: skip

    out = _Out({}, {}, {}, progress or (lambda text: None))
    box = sc.box
    verts = box.vertices()
    plants = verts + box.sample(int(n_samples), seed=seed) if box.names or box.ranges else []
    rows = [sc] + [sc.replace(plant=p, box=box) for p in plants]
    period = reference_period(sc)
    h0, _ = choose_dt(rows, dt, sc.duration)
    h, stride = (h0, max(1, round(BOX_SAMPLE_DT / h0))) if dt is not None else _aligned_dt(h0, period, BOX_SAMPLE_DT)
    nominal, not_run, timings = out.nominal, out.not_run, out.timings
    run = {"dt": h, "tail_from": tail_from, "warn": False}
    _ode_nominal(sc, run, variant, out)
    if mujoco.run:
        options = _mujoco_options(model_path, from_model, variant, controller, mujoco.cc)
        _mujoco_columns(sc, run | options, ("callback",) if friction == "callback" else ("callback", friction), out)
    else:
        not_run["mujoco/callback"] = "not requested"
        if friction != "callback":
            not_run[f"mujoco/{friction}"] = "not requested"
    batch = _box_batch(rows, run | {"stride": stride, "variant": variant}, out) if plants else None
    settings = {
        "duration_s": sc.duration, "dt_s": h, "box_stride": stride, "tail_from_s": tail_from,
        "n_vertices": len(verts) if plants else 0, "n_samples": len(plants) - len(verts) if plants else 0,
        "seed": seed, "period_s": period, "exit_tol": EXIT_TOL,
        "model": str(model_path) if model_path else None, "from_model": from_model,
    }  # fmt: skip
    labels = DESIGN_ENGINES if friction == "callback" else (*DESIGN_ENGINES, f"mujoco/{friction}")
    if variant is not None:
        settings["variant"] = _variant_settings(variant)
    if friction != "callback":
        settings["friction"] = friction
    if controller == "c":
        settings["controller"] = "c (the export-c code, compiled, in MuJoCo's control callback)"
    return DesignRuns(
        scenario=sc, nominal=nominal, not_run=not_run, box=batch, box_plants=plants,
        n_vertices=len(verts) if plants else 0, period=period, settings=settings, timings=timings, engines=labels,
        variant=variant,
    )  # fmt: skip


def require_design_budget(sc: Scenario, *, n_samples: int, dt: float | None, search_budget: int, mujoco: bool,
                          say: Callable[[str], None] | None = None, baseline: bool = False,
                          extra_claims: int = 0) -> None:  # fmt: skip
    """Refuse, before anything runs, a design ledger that would not fit: the nominal runs record every step of
    ``sc`` (in each engine), the box batch and each claim's search record one sample a millisecond.

    Args:
        sc: the design.
        n_samples: random box samples besides the vertices.
        dt: the step (None: the engines' rule).
        search_budget: plants each claim's box search may run.
        mujoco: the MuJoCo column runs too.
        say: prints the estimate when it is long (None: nothing is said).
        baseline: a baseline (``check --baseline``) runs the box batch's rows once more.
        extra_claims: claims besides the design's whose box is searched too (the [metrics] bounds).

    Raises:
        UsageError: memory or time beyond :func:`smc_mujoco.sim.budget.require`'s limits.
    """
    from smc_mujoco.sim.budget import Estimate, available_cores, require
    from smc_mujoco.sim.timestep import choose_dt
    from smc_mujoco.studies.ledger.design_claims import DESIGN_CLAIMS

    h, steps = choose_dt([sc], dt, sc.duration)
    require(Estimate("nominal recording", 2 if mujoco else 1, steps, steps + 1, 1, "mujoco" if mujoco else "ode"))
    box = sc.box
    rows = (1 + box.n_vertices + int(n_samples)) if box.names or box.ranges else 0
    runs = rows * (2 if baseline else 1) + int(search_budget) * (len(DESIGN_CLAIMS) + extra_claims) if rows else 0
    if runs:
        samples = steps // max(1, round(BOX_SAMPLE_DT / h)) + 1
        what = "check run (its box batch and searches)"
        require(Estimate(what, runs, steps, samples, rows, "ode", available_cores()), say)


# --------------------------------------------------------------------------- helpers
