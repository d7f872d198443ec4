"""Engine against engine: the same scenario in MuJoCo and in the analytic ODE, at the same step.

Both engines record every step, so the differences are maxima over every step, not over a
decimated record. MuJoCo's ``native`` friction modes have no ODE twin; they are compared with
the paper's law (the ODE's ``callback``), which is the point: how far MuJoCo's own dry friction
is from Eq. 27.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable
from contextlib import AbstractContextManager
from pathlib import Path

import numpy as np

from smc_mujoco.errors import require_choice
from smc_mujoco.servo.names import FRICTION_MODES
from smc_mujoco.servo.scenario import Scenario, get_scenario
from smc_mujoco.sim.metrics import summary
from smc_mujoco.sim.trajectory import Trajectory
from smc_mujoco.theory.sets import ErrorSet

#: The ODE friction mode each MuJoCo mode is compared against.
ODE_TWIN: dict[str, str] = {
    "callback": "callback",
    "karnopp": "karnopp",
    "native": "callback",
    "native-soft": "callback",
}

#: Why a one-sided Theta is reported left under the sgn law, and which ledger claim covers it: the line
#: ``compare`` and ``simulate`` print beside such a verdict.
THETA_SGN_NOTE = (
    "sgn chattering crosses Θ's one-sided face s = 0 (a finite-step effect, ~k dt/J); ledger claim 5 covers it"
)

#: Summary fields compared side by side (numbers only).
METRIC_FIELDS: tuple[str, ...] = (
    "max_abs_e1",
    "max_abs_e2",
    "max_abs_s",
    "max_abs_u",
    "tail_max_abs_e1",
    "tail_max_abs_e2",
    "tail_max_abs_s",
    "tail_max_abs_u",
    "tv_u_per_s",
    "wall_s",
)


def compare(  # noqa: PLR0913 - public entry point, one keyword-only option per flag of its command (see CONTRIBUTING.md)
    scenario: Scenario | str,
    *,
    friction: str = "callback",
    dt: float | None = None,
    duration: float | None = None,
    tail_from: float = 1.0,
    model_path: str | Path | None = None,
    progress: Callable[[str], AbstractContextManager[Callable[[float], None] | None]] | None = None,
    from_model: bool = False,
    variant=None,
) -> dict[str, object]:
    """Simulate ``scenario`` with both engines at the same step and report the differences.

    Args:
        scenario: a scenario or the name of a paper scenario.
        friction: MuJoCo's friction mode (:data:`smc_mujoco.servo.names.FRICTION_MODES`);
            the ODE runs its twin (:data:`ODE_TWIN`).
        dt: step of both engines, s (None: the default rule, the same for both).
        duration: horizon, s (None: the scenario's).
        tail_from: start of the tail window, s.
        model_path: MuJoCo model file (None: ``models/servo.xml``).
        progress: called with what runs (``"mujoco (callback)"``, then ``"ode (callback), N steps"``) before
            each engine; the context it returns is entered around that run and yields the engine's
            progress callback (fraction done), e.g. :func:`smc_mujoco.progress.run_progress`.
        from_model: MuJoCo keeps the model file's own physics (the scenario's plant must be the file's).
        variant: a plant variant both engines run (:mod:`smc_mujoco.sim.variants`; None: Eq. 26).

    Returns:
        a JSON-ready dict: ``scenario``, ``law``, ``friction``, ``ode_friction``, ``dt``, ``duration``,
        ``steps``; ``max_abs_delta_e1`` (rad), ``max_abs_delta_e2`` (rad/s), ``max_abs_delta_u``
        (N m), ``max_abs_delta_friction`` (N m), maxima over every step of |MuJoCo - ODE|, and
        ``t_max_delta_e1`` (s) where the first one occurs; ``metrics``: for each of
        :data:`METRIC_FIELDS`, ``{"ode", "mujoco", "delta"}`` (delta = MuJoCo - ODE; None where a
        value is undefined, e.g. an empty tail); ``sets``: for each of the scenario's sets,
        whether each engine stayed inside (exact, from per-step stats), the face of its smallest
        margin, ``agree`` and, where :func:`theta_exit_explained`, ``why`` (:data:`THETA_SGN_NOTE`);
        ``verdicts_agree``: all sets agree.

    Raises:
        UsageError: bad options (as the engines raise them).
        SimulationError: an engine diverged.
    """
    from smc_mujoco.sim import engines

    sc = get_scenario(scenario) if isinstance(scenario, str) else scenario
    require_choice("friction", friction, FRICTION_MODES)
    twin = ODE_TWIN[friction]
    stage = progress or (lambda what: contextlib.nullcontext(None))
    common = {"dt": dt, "duration": duration, "tail_from": tail_from, "warn": False, "variant": variant}
    # MuJoCo first: a bad model file or option is refused before anything has run or printed
    with stage(f"mujoco ({friction})") as p:
        model = {"model_path": model_path, "from_model": from_model} if variant is None else {}
        b = engines.simulate(sc, engine="mujoco", friction=friction, progress=None if variant else p, **model,
                             **common)  # fmt: skip
    with stage(f"ode ({twin}), {b.steps} steps") as p:
        a = engines.simulate(sc, engine="ode", friction=twin, progress=None if variant else p, **common)
    if (b.dt, b.steps) != (a.dt, a.steps):  # pragma: no cover - both take the step from timestep.choose_dt
        raise RuntimeError(f"the engines took different steps ({a.steps} vs {b.steps})")
    de1 = np.abs(b.e1[0] - a.e1[0])
    j = int(np.argmax(de1))
    out: dict[str, object] = {
        "scenario": sc.name,
        "law": sc.law,
        "friction": friction,
        "ode_friction": twin,
        "dt": a.dt,
        "duration": a.duration,
        "steps": a.steps,
        "max_abs_delta_e1": float(de1[j]),
        "t_max_delta_e1": float(a.t[j]),
        "max_abs_delta_e2": float(np.abs(b.e2[0] - a.e2[0]).max()),
        "max_abs_delta_u": float(np.abs(b.u[0] - a.u[0]).max()),
        "max_abs_delta_friction": float(np.abs(b.friction[0] - a.friction[0]).max()),
    }
    sa, sb = summary(a), summary(b)
    out["metrics"] = {k: _side_by_side(sa[k], sb[k]) for k in METRIC_FIELDS}
    out["sets"] = _set_verdicts(sc, a, b)
    out["verdicts_agree"] = all(v["agree"] for v in out["sets"].values())
    return out


def _side_by_side(x: object, y: object) -> dict[str, float | None]:
    def num(v: object) -> float | None:
        return float(v) if isinstance(v, (int, float)) and math.isfinite(v) else None

    xo, yo = num(x), num(y)
    return {"ode": xo, "mujoco": yo, "delta": None if xo is None or yo is None else yo - xo}


def _set_verdicts(sc: Scenario, a: Trajectory, b: Trajectory) -> dict[str, dict[str, object]]:
    from smc_mujoco.theory.sets import EXIT_TOL, sets_for

    out: dict[str, dict[str, object]] = {}
    for st in sets_for(sc):
        ma = float(st.stats_margin(a.stats)[0])
        mb = float(st.stats_margin(b.stats)[0])
        ia, ib = ma >= -EXIT_TOL, mb >= -EXIT_TOL
        fa, fb = _worst_face(st, a.stats), _worst_face(st, b.stats)
        out[st.name] = {
            "label": st.label,
            "ode_inside": ia,
            "mujoco_inside": ib,
            "ode_min_margin": ma,
            "mujoco_min_margin": mb,
            "ode_worst_face": fa,
            "mujoco_worst_face": fb,
            "agree": ia == ib,
        }
        why = exit_note(sc.law, st, a.stats) or exit_note(sc.law, st, b.stats)
        if why:
            out[st.name]["why"] = why
    return out


def exit_note(law: str, st: ErrorSet, stats: dict[str, np.ndarray]) -> str | None:
    """:data:`THETA_SGN_NOTE` if a run (its per-step ``stats``, plant 0) left ``st`` the way sgn chattering does.

    That is: the run left the set (exact, over every step) and its smallest margin lies on the face
    :func:`theta_exit_explained` accepts. None otherwise (stayed inside, or a real exit).

    Args:
        law: the control law of the run.
        st: the set.
        stats: the trajectory's per-step statistics (``Trajectory.stats``).
    """
    from smc_mujoco.theory.sets import EXIT_TOL

    left = float(st.stats_margin(stats)[0]) < -EXIT_TOL
    return THETA_SGN_NOTE if left and theta_exit_explained(law, st, _worst_face(st, stats)) else None


def _worst_face(st: ErrorSet, stats: dict[str, np.ndarray]) -> str:
    """The face of the smallest margin over every step ("e1", "s_hi", "s_lo"), from the per-step stats."""
    parts = {
        "s_hi": (st.s_hi - float(stats["max_s"][0])) / st.s_half,
        "s_lo": (float(stats["min_s"][0]) - st.s_lo) / st.s_half,
    }
    if st.bounded:
        parts["e1"] = (st.e1_max - float(stats["max_abs_e1"][0])) / st.e1_half
    return min(parts, key=parts.__getitem__)


def theta_exit_explained(law: str, st: ErrorSet, face: str) -> bool:
    """Whether leaving ``st`` through ``face`` is the sgn law's discrete chatter across Theta's face s = 0.

    Theta (Eq. 11) is one-sided: closed at s = 0, the face on which the paper's (continuous) solution
    slides. A fixed-step sgn law overshoots s = 0 at every step after reaching it, so the recorded
    state is outside Theta by a chatter of order k dt / J; claim 5 of the ledger checks Theta's bounds
    with that in view. Any other face, or any other law, is a real exit.

    Args:
        law: the control law (``"sgn"``, ``"atan"``, ...).
        st: the set.
        face: the face of the smallest margin: ``"e1"``, ``"s_hi"`` or ``"s_lo"``.
    """
    if st.name != "Theta" or law != "sgn":
        return False
    zero_faces = {f for f, v in (("s_lo", st.s_lo), ("s_hi", st.s_hi)) if v == 0.0}
    return face in zero_faces


def format_table(result: dict[str, object]) -> str:
    """The comparison as a plain-text table (what ``smc-mujoco compare`` prints without --json)."""
    r = result
    lines = [
        f"{r['scenario']}: MuJoCo ({r['friction']}) vs ODE ({r['ode_friction']}), dt = {r['dt']:.4g} s, "
        f"{r['duration']:g} s, {r['steps']} steps",
        f"  max |delta e1|  {r['max_abs_delta_e1']:.3e} rad (at t = {r['t_max_delta_e1']:.4g} s)",
        f"  max |delta e2|  {r['max_abs_delta_e2']:.3e} rad/s",
        f"  max |delta u|   {r['max_abs_delta_u']:.3e} N m",
        f"  max |delta F|   {r['max_abs_delta_friction']:.3e} N m",
        "",
        f"  {'metric':<18}{'ode':>14}{'mujoco':>14}{'delta':>14}",
    ]

    def fmt(v: float | None) -> str:
        return f"{v:>14.6g}" if v is not None else f"{'-':>14}"

    for key, row in r["metrics"].items():
        lines.append(f"  {key:<18}{fmt(row['ode'])}{fmt(row['mujoco'])}{fmt(row['delta'])}")
    if r["sets"]:
        lines.append("")
        for v in r["sets"].values():
            yes = {True: "inside", False: "LEFT"}
            lines.append(
                f"  {v['label']}: ode {yes[v['ode_inside']]} (margin {v['ode_min_margin']:.4g}), "
                f"mujoco {yes[v['mujoco_inside']]} (margin {v['mujoco_min_margin']:.4g})"
                + ("" if v["agree"] else "  <- verdicts differ")
                + (f"  <- {v['why']}" if v.get("why") else "")
            )
    return "\n".join(lines)
