"""How much of each non-ideality a design tolerates: claims swept over a variant parameter, and their frontier.

At every sweep point the scenario's design runs over the nominal plant and the 32 vertices of its
box (one plant list, the scenario's own e(0)), under the :class:`~smc_mujoco.sim.variants.variant.Variant`
with the varied parameter set. Each claim gets a verdict and a signed margin (>= 0: holds):

==============  ===========================================================================
invariant       the start set (Delta_delta for case A, Omega for B and C) holds every run at
                every step: the smallest set margin of :meth:`ErrorSet.stats_margin` (>= -EXIT_TOL)
reaching        every run enters the case's last set and stays, by ``max(2 t_ideal, 0.1 s)``:
                ``1 - t / bound`` (-1 when a run never settles there)
max_e1          max|e1| within twice the ideal plant's: ``1 - max|e1| / (2 ideal)``
control         |u| within the law's bound k (or u_max): ``1 - max|u| / k``
tv              TV(u)/T within twice the ideal plant's: ``1 - TV / (2 ideal)``
engines         (``engine="both"``) MuJoCo and the ODE agree on the nominal plant to 1e-9 rad:
                ``1 - max|x_mujoco - x_ode| / 1e-9``
==============  ===========================================================================

"Ideal" is the paper's plant under the same controller (every variant field at its default).
Sensor parameters (encoder_counts, delay, noise_std) need a sampled controller: on a continuous
scenario the sweep, and its ideal, sample at :data:`SENSOR_RATE`, so the frontier isolates the
sensor effect from the sampling's (vary sample_rate for that one).

The frontier of each claim is bracketed between the last sweep value that holds and the first that
fails (in the sweep's order, from benign to harsh) and refined by bisection to an eighth of the
sweep step (integers: to adjacent values).
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Callable
from typing import Any

import numpy as np

from smc_mujoco.errors import UsageError
from smc_mujoco.servo.scenario import Scenario
from smc_mujoco.sim.timestep import choose_dt

#: Parameters a sweep can vary: the Variant field (or "sample_rate", the scenario's), its kind, its unit.
VARY: dict[str, tuple[str, str]] = {
    "tau_e": ("float", "s"),
    "shaft_k": ("float", "N m/rad"),
    "shaft_d": ("float", "N m s/rad"),
    "mgl": ("float", "N m"),
    "gear": ("float", "1"),
    "armature": ("float", "kg m^2"),
    "noise_std": ("float", "rad"),
    "sigma0": ("float", "N m/rad"),
    "encoder_counts": ("int", "counts/rev"),
    "delay": ("int", "samples"),
    "sample_rate": ("float", "Hz"),
}
#: Parameters that need a sampled controller.
SENSOR_PARAMS = ("encoder_counts", "delay", "noise_std")
#: Controller rate for sensor sweeps of a continuous scenario, Hz.
SENSOR_RATE = 10_000.0
#: The claims, in report order.
CLAIMS = ("invariant", "reaching", "max_e1", "control", "tv", "engines")
#: A metric holds while within this factor of the ideal plant's.
FACTOR = 2.0
#: Reaching-time floor of the bound, s (an ideal plant already inside its set reaches at t = 0).
REACH_FLOOR = 0.1
#: Engines agree to this, rad.
AGREE = 1e-9
#: Bisection stops at this fraction of the sweep step.
REFINE = 1.0 / 8.0
#: Sweep points at most.
MAX_POINTS = 200


def parse_vary(text: str) -> tuple[str, list[float]]:
    """``NAME=V1,V2,...`` or ``NAME=START:STOP:N`` (N evenly spaced values, both ends included).

    Args:
        text: the option's value.

    Returns:
        ``(name, values)``; integers for integer parameters.

    Raises:
        UsageError: an unknown name, a malformed list or range, fewer than two values, or a value the
            parameter cannot take (a non-integer count).
    """
    name, sep, rest = text.partition("=")
    name = name.strip()
    if not sep:
        raise UsageError(f"--vary {text!r} must be NAME=V1,V2,... or NAME=START:STOP:N")
    if name not in VARY:
        raise UsageError(f"--vary name {name!r} is not known; allowed: {', '.join(VARY)}")
    kind = VARY[name][0]
    ranged = re.fullmatch(r"[^:,]+:[^:,]+:[^:,]+", rest) is not None
    try:
        if ranged:
            a, b, n = rest.split(":")
            start, stop, count = float(a), float(b), int(n)
        else:
            values = [float(v) for v in rest.split(",")]
    except ValueError:
        raise UsageError(f"--vary {text!r} must be NAME=V1,V2,... or NAME=START:STOP:N with numbers") from None
    if ranged:
        if count < 2 or count > MAX_POINTS:
            raise UsageError(f"--vary {text!r}: N={count} must lie between 2 and {MAX_POINTS}")
        if not math.isfinite(stop - start):  # before linspace, which overflows on the way to saying so
            raise UsageError(f"--vary {text!r}: the range must span a finite distance (STOP - START is not finite)")
        values = list(np.linspace(start, stop, count))
    if len(values) < 2 or len(values) > MAX_POINTS:
        raise UsageError(f"--vary {text!r} needs between 2 and {MAX_POINTS} values")
    if not all(math.isfinite(v) or (name == "shaft_k" and v == math.inf) for v in values):
        raise UsageError(f"--vary {text!r}: the values must be finite numbers")
    if kind == "int":
        if any(v != round(v) or v < 0 for v in values):
            raise UsageError(f"--vary {text!r}: {name} takes integers >= 0")
        values = [int(round(v)) for v in values]
    return name, [v if kind == "int" else float(v) for v in values]


def configure(base: Scenario, name: str, value: float, variant: Any = None) -> tuple[Scenario, Any]:
    """The scenario and variant of one sweep point: ``variant`` (default: the paper's plant) with ``name`` = ``value``.

    Raises:
        UsageError: a value the variant or the scenario refuses.
    """
    from smc_mujoco.sim.variants.variant import Variant

    var = Variant() if variant is None else variant
    sc = base
    if name == "sample_rate":
        return sc.replace(sample_rate=value), var
    if name in SENSOR_PARAMS and sc.sample_rate is None:
        sc = sc.replace(sample_rate=SENSOR_RATE)
    if name == "sigma0":
        return sc, dataclasses.replace(var, friction="lugre", sigma0=value, sigma1=2.0 * math.sqrt(value * sc.plant.J))
    return sc, dataclasses.replace(var, **{name: value})


def parse_with(items: list[str], varied: list[str], base: Any = None) -> Any:
    """The fixed part of every sweep point's variant from ``NAME=VALUE`` items (``--with``).

    Args:
        items: ``NAME=VALUE`` strings; NAME a :class:`~smc_mujoco.sim.variants.variant.Variant` field.
        varied: the names the sweep varies (they cannot be fixed too).
        base: the variant the items change (an experiment file's [variant]); None: the paper's plant.

    Raises:
        UsageError: a malformed item, an unknown or varied name, or a value of the wrong kind.
    """
    from smc_mujoco.sim.variants.variant import Variant

    fields = {f.name: f for f in dataclasses.fields(Variant)}
    changes: dict[str, Any] = {}
    for item in items:
        name, sep, text = item.partition("=")
        if not sep:
            raise UsageError(f"--with {item!r} must be NAME=VALUE")
        if name not in fields:
            raise UsageError(f"--with name {name!r} is not known; allowed: {', '.join(fields)}")
        if name in varied:
            raise UsageError(f"--with {name} is also varied; fix it or vary it")
        default = fields[name].default
        try:
            if isinstance(default, bool):
                if text not in ("0", "1", "true", "false"):
                    raise ValueError
                value: Any = text in ("1", "true")
            elif isinstance(default, int):
                value = int(text)
            elif isinstance(default, float):
                value = float(text)
            else:
                value = text
        except ValueError:
            raise UsageError(f"--with {item!r}: {name} takes a {type(default).__name__}") from None
        changes[name] = value
    return dataclasses.replace(base, **changes) if base is not None else Variant(**changes)


def plants(sc: Scenario) -> list[Scenario]:
    """The nominal plant and the 32 vertices of the scenario's box, each a scenario (the box kept)."""
    return [sc] + [sc.replace(plant=p, box=sc.box, name=f"{sc.name}/v{j}") for j, p in enumerate(sc.box.vertices())]


def _metrics(sc: Scenario, trajs: list[Any]) -> dict[str, float]:
    from smc_mujoco.theory.sets import case_sets

    cs = case_sets(sc)
    st = {k: np.concatenate([t.stats[k] for t in trajs]) for k in trajs[0].stats}
    out = {
        "max_e1": float(st["max_abs_e1"].max()),
        "max_u": float(st["max_abs_u"].max()),
        "tv": float(max(t.stats["tv_u"][0] / t.duration for t in trajs)),
        "invariant": math.nan,
        "reach": math.nan,
    }
    if cs is not None:
        out["invariant"] = float(cs.start.stats_margin(st).min())
        last = cs.sets[-1]
        reach = 0.0
        for t in trajs:
            m = np.minimum.reduce(list(last.face_margins(t.e1[0], t.e2[0]).values()))
            outside = np.flatnonzero(m < -1e-9)
            if outside.size and outside[-1] == m.size - 1:
                reach = math.inf  # not settled at the end
                break
            if outside.size:
                reach = max(reach, float(t.t[outside[-1] + 1]))
        out["reach"] = reach
    return out


def evaluate(sc: Scenario, var: Any, *, engine: str, duration: float) -> tuple[dict[str, float], Any]:
    """Run one sweep point over the plants (one batch where they share a grid); returns the metrics and the
    nominal plant's trajectory."""
    from smc_mujoco.sim.variants import ode as vo

    trajs = vo.simulate_each(plants(sc), var, duration=duration)
    m = _metrics(sc, trajs)
    m["agree"] = math.nan
    if engine in ("mujoco", "both"):
        from smc_mujoco.sim.variants import mujoco as vm

        tm = vm.simulate(sc, var, duration=duration)
        m["agree"] = float(np.abs(tm.x - trajs[0].x).max())
    return m, trajs[0]


def margins(m: dict[str, float], ideal: dict[str, float], k_bound: float) -> dict[str, float]:
    """Each claim's signed margin (>= 0: holds; NaN: not evaluated) from a point's and the ideal's metrics."""
    from smc_mujoco.theory.sets import EXIT_TOL

    bound = max(FACTOR * ideal["reach"], REACH_FLOOR)
    return {
        "invariant": m["invariant"] + EXIT_TOL if math.isfinite(m["invariant"]) else math.nan,
        "reaching": (1.0 - m["reach"] / bound) if math.isfinite(m["reach"]) else (-1.0 if m["reach"] == math.inf
                                                                                  else math.nan),  # fmt: skip
        "max_e1": 1.0 - m["max_e1"] / (FACTOR * ideal["max_e1"]),
        "control": 1.0 - m["max_u"] / k_bound,
        "tv": 1.0 - m["tv"] / (FACTOR * ideal["tv"]),
        "engines": 1.0 - m["agree"] / AGREE,
    }


def _bisect(f: Callable[[float], dict[str, float]], claim: str, lo: float, hi: float, integer: bool,
            tol: float) -> tuple[float, float]:  # fmt: skip
    """Narrow ``[lo (holds), hi (fails)]`` for ``claim`` until ``|hi - lo| <= tol`` (integers: adjacent)."""
    while abs(hi - lo) > (1 if integer else tol):
        mid = (lo + hi) // 2 if integer else 0.5 * (lo + hi)
        if f(mid)[claim] >= 0.0:
            lo = mid
        else:
            hi = mid
    return lo, hi


def _require_budget(scenario: Scenario, vary: list[tuple[str, list[float]]], duration: float, say) -> None:
    """The sweep's estimate (its points and, for one parameter, the bisection's 3 more per claim, each over
    every plant at the paper rule's step, timed as on one core: a point's batch spreads its plants over the
    threads), refused when it does not fit (a variant may shorten the step further: the engine asks again then)."""
    from smc_mujoco.sim.budget import Estimate, require

    points = math.prod(len(v) for _, v in vary) + (3 * len(CLAIMS) if len(vary) == 1 else 0)
    n_plants = len(plants(scenario))
    _, steps = choose_dt([scenario.replace(duration=duration)], None, duration)
    # a point's plants are held together, and each point's nominal run is kept for the report
    require(Estimate("robustness sweep", (1 + points) * n_plants, steps, steps + 1, n_plants + points), say)


def run_robustness(
    scenario: Scenario,
    vary: list[tuple[str, list[float]]],
    *,
    engine: str = "ode",
    duration: float = 1.0,
    fixed: Any = None,
    progress: Callable[[int], None] | None = None,
    say: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Sweep one or two variant parameters and find each claim's frontier.

    Args:
        scenario: the design (its gains, case, box).
        vary: one or two ``(name, values)`` (:func:`parse_vary`); with two, a grid, and the frontier of the
            first along its values for each value of the second (brackets only, no bisection).
        engine: "ode", or "both" (adds the engines claim: MuJoCo on the nominal plant at every point).
        duration: horizon of every run, s.
        fixed: the variant every point starts from (:func:`parse_with`; None: the paper's plant); the ideal
            stays the paper's plant.
        progress: called with 1 after each simulated point (sweep or bisection).
        say: prints one progress line (the up-front estimate, when it is long); None: nothing is said.

    Returns:
        a JSON-ready dict: settings, ideal metrics, points (values, metrics, margins, verdicts), frontier,
        and ``first_failing`` (the first sweep point at which a claim fails, or None) with its trajectory
        under the key ``_first_failing_traj`` (not JSON; the caller writes the recording).

    Raises:
        UsageError: no or more than two parameters, an unknown engine, a value a variant refuses, or a
            sweep too large for memory or a day's run (:func:`smc_mujoco.sim.budget.require`).
    """
    from smc_mujoco.sim.variants.variant import Variant

    fixed = Variant() if fixed is None else fixed
    _check_sweep(scenario, vary, engine, fixed)
    _require_budget(scenario, vary, duration, say)
    tick = progress or (lambda n: None)
    claims = [c for c in CLAIMS if c != "engines" or engine == "both"]
    # the ideal plant under the sweep's controller: a sensor sweep of a continuous design samples it
    ideal_sc = scenario
    if any(name in SENSOR_PARAMS for name, _ in vary) and scenario.sample_rate is None:
        ideal_sc = scenario.replace(sample_rate=SENSOR_RATE)
    ideal, _ = evaluate(ideal_sc, Variant(), engine="ode", duration=duration)
    tick(1)
    point = _Points(scenario, vary, fixed, engine, duration, ideal, min(scenario.k, scenario.u_max), tick)

    outer = [()] if len(vary) == 1 else [(v,) for v in vary[1][1]]
    points, frontier = [], []
    first_failing = None
    for rest in outer:
        for v in vary[0][1]:
            entry, failing = _point_entry(point, (v, *rest), claims)
            points.append(entry)
            if first_failing is None:
                first_failing = failing
        frontier += [_frontier_row(point, rest, c) for c in claims]
    return _report(point, claims, points, frontier, first_failing)


def _check_sweep(scenario: Scenario, vary: list[tuple[str, list[float]]], engine: str, fixed: Any) -> None:
    """Refuse a sweep of no or three parameters, an unknown engine, one parameter twice or a value the variant
    or the scenario refuses: before any run."""
    if not 1 <= len(vary) <= 2:
        raise UsageError(f"--vary was given {len(vary)} times; give it once or twice")
    if engine not in ("ode", "both"):
        raise UsageError(f"engine={engine!r} is not known; allowed: ode, both")
    if len(vary) == 2 and vary[0][0] == vary[1][0]:
        raise UsageError(f"--vary {vary[0][0]} was given twice; vary two different parameters")
    for name, values in vary:
        for v in values:
            configure(scenario, name, v, fixed)  # a value the variant or the scenario refuses: before any run


@dataclasses.dataclass
class _Points:
    """The sweep's points, each simulated once: ``point(values)`` is ``(metrics, margins, (scenario, traj))``.

    Attributes:
        scenario, vary, fixed, engine, duration: as :func:`run_robustness` was given them.
        ideal: the ideal plant's metrics; ``k_bound`` the control bound the margins take, N m.
        tick: called with 1 after each simulated point.
        cache: values -> the point.
    """

    scenario: Scenario
    vary: list[tuple[str, list[float]]]
    fixed: Any
    engine: str
    duration: float
    ideal: dict[str, float]
    k_bound: float
    tick: Callable[[int], None]
    cache: dict[tuple[float, ...], tuple[dict[str, float], dict[str, float], Any]] = dataclasses.field(
        default_factory=dict
    )

    def __call__(self, values: tuple[float, ...]) -> tuple[dict[str, float], dict[str, float], Any]:
        if values not in self.cache:
            sc, var = self.scenario, self.fixed
            for (name, _), v in zip(self.vary, values, strict=True):
                sc, var = configure(sc, name, v, var)
            m, traj = evaluate(sc, var, engine=self.engine, duration=self.duration)
            mg = margins(m, self.ideal, self.k_bound)
            self.cache[values] = (m, mg, (sc, traj))
            self.tick(1)
        return self.cache[values]


def _point_entry(point: _Points, values: tuple[float, ...], claims: list[str]) -> tuple[dict[str, Any], Any]:
    """The report's entry of one sweep point, and the point as ``first_failing`` takes it when a claim fails
    there (else None)."""
    m, mg, (sc, traj) = point(values)
    holds = {c: bool(mg[c] >= 0.0) if math.isfinite(mg[c]) else None for c in claims}
    entry = {"values": dict(zip([n for n, _ in point.vary], values, strict=True)), "metrics": m,
             "margins": {c: mg[c] for c in claims}, "holds": holds}  # fmt: skip
    if any(math.isfinite(mg[c]) and mg[c] < 0.0 for c in claims):
        return entry, {"values": entry["values"], "scenario": sc, "traj": traj}
    return entry, None


def _frontier_row(point: _Points, rest: tuple[float, ...], c: str) -> dict[str, Any]:
    """Claim ``c``'s frontier along the first parameter at the other's value ``rest`` (bisected with one)."""
    vary = point.vary
    name0, vals0 = vary[0]
    integer = VARY[name0][0] == "int"
    row: dict[str, Any] = {"claim": c, "outer": dict(zip([n for n, _ in vary[1:]], rest, strict=True))}
    mgs = [point((v, *rest))[1][c] for v in vals0]
    fails = [j for j, x in enumerate(mgs) if math.isfinite(x) and x < 0.0]
    if not all(math.isfinite(x) for x in mgs):
        row.update(status="not evaluated")
    elif not fails:
        row.update(status="holds over the sweep", last_holds=vals0[-1], first_fails=None)
    elif fails[0] == 0:
        row.update(status="fails from the first value", last_holds=None, first_fails=vals0[0])
    else:
        lo, hi = vals0[fails[0] - 1], vals0[fails[0]]
        row.update(status="bracketed", bracket=[lo, hi])
        if len(vary) == 1:
            step = abs(hi - lo)
            lo, hi = _bisect(lambda x: point((x,))[1], c, lo, hi, integer, REFINE * step)
            row["tolerance"] = 1 if integer else REFINE * step
        row.update(last_holds=lo, first_fails=hi)
    return row


def _report(point: _Points, claims: list[str], points: list, frontier: list, first_failing: Any) -> dict[str, Any]:
    """:func:`run_robustness`'s result."""
    scenario, fixed = point.scenario, point.fixed
    curve = sorted(((vals[0], mg) for vals, (_, mg, _) in point.cache.items() if len(vals) == 1), key=lambda r: r[0])
    return {
        "scenario": scenario.name,
        "vary": [{"name": n, "values": v, "unit": VARY[n][1]} for n, v in point.vary],
        "fixed": {f.name: getattr(fixed, f.name) for f in dataclasses.fields(fixed)
                  if getattr(fixed, f.name) != f.default},  # fmt: skip
        "engine": point.engine,
        "duration": point.duration,
        "plants": 1 + len(scenario.box.vertices()),
        "claims": claims,
        "ideal": point.ideal,
        "k_bound": point.k_bound,
        "points": points,
        "frontier": frontier,
        "curve": [{"value": v, "margins": {c: mg[c] for c in claims}} for v, mg in curve],
        "first_failing": None if first_failing is None else {"values": first_failing["values"]},
        "verdict": "holds" if first_failing is None else "fails",
        "_first_failing": first_failing,
    }
