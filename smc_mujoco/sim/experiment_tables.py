"""The readers of an experiment file's tables that check more than one key at a time.

Each takes a :class:`~smc_mujoco.sim.experiment_schema.Table` (which checks one key) and returns the
table's spec; :func:`smc_mujoco.sim.experiment.parse_experiment` puts them together.
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING

from smc_mujoco.errors import UsageError
from smc_mujoco.servo.moves import KIND_KEYS, MOVE_KINDS
from smc_mujoco.servo.names import DISCRETIZATIONS, LAWS
from smc_mujoco.servo.references import REFERENCE_KINDS
from smc_mujoco.sim.experiment_schema import CASES, KEYS, ControllerSpec, ReferenceSpec, Table
from smc_mujoco.sim.servo_metrics import MetricBounds, parse_metric_bounds

if TYPE_CHECKING:
    from smc_mujoco.sim.variants.variant import Variant


def read_controller(c: Table) -> ControllerSpec:
    """The [controller] table, each key checked.

    Args:
        c: the table as read.
    """
    law = c.choice("law", "atan", tuple(LAWS))
    case = c.choice("case", {"atan": "A", "sgn": "B"}.get(law, "none"), CASES)  # the paper's pairing by default
    return ControllerSpec(
        case="" if case == "none" else case, law=law,
        k=c.number("k", 42.0, low=0.0, strict=True, words=("design",)),
        gamma=c.number("gamma", 141.0, low=0.0, words=("design",)),  # 0: none (sgn); others check > 0
        lam=c.number("lambda", 25.0, low=0.0, strict=True),
        u_max=c.number("u_max", math.inf, low=0.0, strict=True, inf=True),
        sample_rate=none_word(c.number("sample_rate", "continuous", low=0.0, strict=True, words=("continuous",))),
        e_per=c.number("e_per", math.pi / 3600, low=0.0, strict=True),
        beta=c.number("beta", 1.25, low=1.0, strict=True), alpha=c.number("alpha", default_alpha(), low=1.0),
        design_e0=c.pair("design_e0", None, "[e1, e2] (rad, rad/s)"),
        discretization=c.choice("discretization", "explicit", DISCRETIZATIONS),
    )  # fmt: skip


def read_reference(r: Table, metrics_table: Table, source: str) -> tuple[ReferenceSpec, MetricBounds | None]:
    """The [reference] table (only the keys of its kind) and the [metrics] bounds on its moves.

    Args:
        r: the [reference] table.
        metrics_table: the [metrics] table.
        source: the file's name for messages.
    """
    kind = r.choice("kind", "paper", (*REFERENCE_KINDS, *MOVE_KINDS))
    used = {"paper": (), "sine": ("amplitude", "frequency", "offset", "phase"), "file": ("file",), **KIND_KEYS}[kind]
    for key in KEYS["reference"]:
        if key == "kind":
            continue
        if key in r and key not in used:
            raise UsageError(f'{source}: [reference] {key} does not apply to kind="{kind}"; remove it')
    if kind == "file" and "file" not in r:
        raise UsageError(f'{source}: [reference] kind="file" needs file (a CSV of t, x_d)')
    if kind == "sine" and "amplitude" not in r:
        raise UsageError(f'{source}: [reference] kind="sine" needs amplitude (rad) and frequency (Hz)')
    reference = ReferenceSpec(
        kind=kind, amplitude=r.number("amplitude", 0.0),
        frequency=r.number("frequency", 1.0, low=0.0, strict=True), offset=r.number("offset", 0.0),
        file=r.text("file", ""), phase=r.number("phase", 0.0),
        params=tuple((k, r.raw[k]) for k in KIND_KEYS.get(kind, ()) if k in r),
    )  # fmt: skip
    metrics = parse_metric_bounds(metrics_table)
    if metrics is not None and kind not in MOVE_KINDS:
        raise UsageError(f'{source}: [metrics] bounds the moves of a "step" or "move" reference; kind="{kind}" '
                         "has none (remove [metrics] or give such a reference)")  # fmt: skip
    return reference, metrics


def read_variant(v: Table, source: str) -> Variant | None:
    """The [variant] table as a :class:`Variant` (None when it gives no field); each field checked by its type.

    Args:
        v: the table as read.
        source: the file's name for messages.
    """
    from smc_mujoco.sim.variants.variant import VARIANT_FRICTIONS, VARIANT_LAWS, VELOCITY_ESTIMATES
    from smc_mujoco.sim.variants.variant import Variant as _V

    if not v.raw:
        return None
    choices = {"velocity": VELOCITY_ESTIMATES, "friction": VARIANT_FRICTIONS, "law": VARIANT_LAWS}
    values: dict[str, object] = {}
    for f in dataclasses.fields(_V):
        if f.name not in v:
            continue
        if f.name in choices:
            values[f.name] = v.choice(f.name, f.default, choices[f.name])
        elif isinstance(f.default, bool):
            values[f.name] = v.flag(f.name, f.default)
        elif isinstance(f.default, int):
            values[f.name] = v.integer(f.name, f.default, low=0)
        else:
            values[f.name] = v.number(f.name, f.default, low=0.0, inf=f.name == "shaft_k")
    try:
        return _V(**values)
    except UsageError as exc:
        raise UsageError(f"{source}: [variant] {exc}") from None


def none_word(value: float | str) -> float | None:
    """``None`` for a word (``"continuous"``, ``"auto"``), else the number."""
    return None if isinstance(value, str) else value


def default_alpha() -> float:
    """The design's default alpha (Appendix A), read where the design rules live."""
    from smc_mujoco.theory.design import DEFAULT_ALPHA

    return DEFAULT_ALPHA
