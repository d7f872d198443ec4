"""The ``--reference KIND:KEY=VALUE,...`` flag of ``simulate`` and the servo fields a step or a move adds.

The flag takes the keys an experiment file's [reference] table takes (:data:`smc_mujoco.servo.moves.KIND_KEYS`
for a step and a move; amplitude, frequency, offset, phase for a sine; none for Eq. 29), so
``--reference move:distance=0.5,v_max=2,a_max=20,dwell=0.5`` is the table ``kind = "move"``,
``distance = 0.5``, ... With ``--config`` the experiment is built again with that table (a gain
``"design"`` is designed for the new reference's bounds); with ``--scenario`` the paper's scenario runs it
with its own gains. A recorded profile is an experiment file's (``kind = "file"``), not the flag's.
"""

from __future__ import annotations

import dataclasses

from smc_mujoco.errors import UsageError
from smc_mujoco.servo.moves import (
    KIND_KEYS,
    MOVE_KINDS,
    PiecewiseReference,
    reference_from_params,
)
from smc_mujoco.servo.references import Reference, make_reference
from smc_mujoco.sim.experiment_schema import ReferenceSpec

#: The kinds the flag takes.
FLAG_KINDS: tuple[str, ...] = ("paper", "sine", *MOVE_KINDS)
_SINE_KEYS: tuple[str, ...] = ("amplitude", "frequency", "offset", "phase")


def reference_from_flag(text: str) -> tuple[ReferenceSpec, Reference]:
    """The [reference] table and the reference of ``--reference TEXT``.

    Args:
        text: ``KIND`` or ``KIND:KEY=VALUE,...``.

    Raises:
        UsageError: an unknown kind or key, a missing or bad value (the flag, the key and what is allowed).
    """
    kind, params = parse_reference_flag(text)
    try:
        if kind not in FLAG_KINDS:
            raise UsageError(f"kind {kind!r} is not known; allowed: {', '.join(FLAG_KINDS)}")
        if kind in MOVE_KINDS:
            signal: Reference = reference_from_params(kind, params)
            given = tuple((k, params[k]) for k in KIND_KEYS[kind] if k in params)
            amp = float(params["amplitude"]) if kind == "step" else 0.0  # type: ignore[arg-type]
            return ReferenceSpec(kind=kind, amplitude=amp, params=given), signal
        allowed = _SINE_KEYS if kind == "sine" else ()
        for key in params:
            if key not in allowed:
                raise UsageError(f"{key} does not apply to kind={kind!r}; allowed: {', '.join(allowed) or 'no keys'}")
        if kind == "sine" and not {"amplitude", "frequency"} <= set(params):
            raise UsageError("kind='sine' needs amplitude (rad) and frequency (Hz)")
        values = {k: float(v) if not isinstance(v, (bool, str)) else v for k, v in params.items()}
        signal = make_reference(kind, **values)  # type: ignore[arg-type]
        return ReferenceSpec(kind=kind, **values), signal  # type: ignore[arg-type]
    except (UsageError, TypeError, ValueError) as exc:
        raise UsageError(f"--reference {text!r}: {exc}") from None


def with_reference(exp, spec: ReferenceSpec):
    """The experiment ``exp`` built again with the [reference] table ``spec`` (its other tables as they are).

    Args:
        exp: the :class:`~smc_mujoco.sim.experiment.Experiment` (the command line's overrides applied).
        spec: the new [reference] table.
    """
    from smc_mujoco.sim.experiment import build_experiment

    built = build_experiment(exp.plant, exp.box, exp.controller, spec, exp.start, exp.run, exp.model,
                             base_dir=exp.base_dir, source=exp.source, variant=exp.variant)  # fmt: skip
    return dataclasses.replace(built, bench=exp.bench, identified=exp.identified, metrics=exp.metrics)


def servo_fields(traj, reference: Reference, friction: str) -> dict[str, object]:
    """What ``simulate`` adds for a step or a move: ``servo_metrics`` and, where it dwells, ``friction_note``.

    Args:
        traj: the run (one plant).
        reference: the scenario's reference (nothing is added for another kind).
        friction: the friction mode the run took.
    """
    if not isinstance(reference, PiecewiseReference):
        return {}
    from smc_mujoco.sim.servo_metrics import servo_metrics

    out: dict[str, object] = {"servo_metrics": servo_metrics(traj, reference)}
    if reference.dwells and friction != "karnopp":
        out["friction_note"] = (
            f"note: the reference dwells and friction is {friction!r}: the errors in a dwell depend on the friction "
            "at rest; --friction karnopp models the servo sticking there (stick-slip)"
        )
    return out


def parse_reference_flag(text: str) -> tuple[str, dict[str, object]]:
    """``KIND:KEY=VALUE,...`` (``--reference move:distance=0.5,v_max=2,a_max=20,dwell=0.5``) as (kind, params).

    Values are numbers, ``true``/``false`` or words (a profile); ``paper`` alone is Eq. 29, and
    ``sine:amplitude=...,frequency=...`` a sine.

    Args:
        text: the flag's value.

    Raises:
        UsageError: an item that is not KEY=VALUE, a key given twice.
    """
    kind, _, rest = text.partition(":")
    kind = kind.strip()
    params: dict[str, object] = {}
    for item in filter(None, (s.strip() for s in rest.split(","))):
        key, eq, raw = item.partition("=")
        key, raw = key.strip(), raw.strip()
        if not eq or not key or not raw:
            raise UsageError(f"--reference {text!r}: {item!r} is not KEY=VALUE; write KIND:KEY=VALUE,KEY=VALUE")
        if key in params:
            raise UsageError(f"--reference {text!r}: {key} is given twice")
        params[key] = _flag_value(raw)
    return kind, params


def _flag_value(raw: str) -> object:
    if raw in ("true", "false"):
        return raw == "true"
    try:
        return int(raw)
    except ValueError:
        pass
    try:
        return float(raw)
    except ValueError:
        return raw
