"""An experiment written back as an experiment file, a comment (unit, allowed values) beside every key.

The comments come from :data:`smc_mujoco.sim.experiment_schema.KEYS`, the one list of keys the reader takes,
so :func:`smc_mujoco.sim.experiment.parse_experiment` reads what :func:`experiment_to_toml` writes back equal.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from smc_mujoco.servo.moves import move_rows
from smc_mujoco.servo.params import PARAM_NAMES, UncertaintyBox
from smc_mujoco.sim.bench.spec import bench_rows
from smc_mujoco.sim.experiment_schema import KEYS, toml_value
from smc_mujoco.sim.servo_metrics import metric_rows

if TYPE_CHECKING:
    from smc_mujoco.sim.experiment import Experiment


def _variant_rows(variant) -> list[tuple[str, object, bool]]:
    """The [variant] table's rows: the fields given (those off the paper's plant), the others as examples."""
    import dataclasses

    from smc_mujoco.sim.variants.variant import Variant

    paper = Variant()
    v = variant if variant is not None else paper
    return [(f.name, getattr(v, f.name), variant is None or getattr(v, f.name) == getattr(paper, f.name))
            for f in dataclasses.fields(Variant)]  # fmt: skip


def _edges(box: UncertaintyBox, name: str) -> tuple[float, float]:
    """The box's edges of ``name`` to 6 digits (for a commented-out example range)."""
    return float(f"{box.lower(name):.6g}"), float(f"{box.upper(name):.6g}")


def experiment_to_toml(exp: Experiment) -> str:
    """The experiment as an experiment file, a comment on every key; :func:`parse_experiment` reads it back equal.

    Keys at their "not given" state (no model file, no set to draw starts in, no per-parameter range)
    are written as commented-out examples.
    """
    c, r, s, u, m = exp.controller, exp.reference, exp.start, exp.run, exp.model
    from_model = {"J", "sigma", "Fc"} if m.from_model else set()
    ranged = {n: (lo, hi) for n, lo, hi in exp.box.ranges}
    sections: dict[str, list[tuple[str, object, bool]]] = {  # (key, value, written as a comment)
        "plant": [(n, getattr(exp.plant, n), n in from_model) for n in PARAM_NAMES],
        "box": [("rel", exp.box.rel, False), ("vary", list(exp.box.names), False)]
        + [(n, list(ranged.get(n, _edges(exp.box, n))), n not in ranged) for n in PARAM_NAMES],
        "controller": [
            ("case", c.case or "none", False), ("law", c.law, False), ("k", c.k, False), ("gamma", c.gamma, False),
            ("lambda", c.lam, False), ("u_max", c.u_max, False),
            ("sample_rate", "continuous" if c.sample_rate is None else c.sample_rate, False),
            ("discretization", c.discretization, False),
            ("e_per", c.e_per, False),
            ("design_e0", list(c.design_e0 if c.design_e0 is not None else s.e0), c.design_e0 is None),
            ("beta", c.beta, False), ("alpha", c.alpha, False),
        ],
        "reference": [("kind", r.kind, False)]
        + [(k, getattr(r, k) if own else ex, not own)
           for k, ex in (("amplitude", 0.05), ("frequency", 2.0), ("offset", 0.0), ("phase", 0.0))
           for own in [r.kind == "sine" or (r.kind == "step" and k == "amplitude")]]
        + [("file", r.file or "profile.csv", r.kind != "file")]
        + move_rows(r.kind, dict(r.params)),
        "start": [("e0", list(s.e0), False), ("set", s.set or "Delta", not s.set),
                  ("n", s.n if s.set else 100, not s.set), ("seed", s.seed, not s.set)],
        "run": [("name", u.name, False), ("duration", u.duration, False), ("friction", u.friction, False),
                ("engine", u.engine, False), ("dt", "auto" if u.dt is None else u.dt, False),
                ("tail_from", u.tail_from, False)],
        "model": [("file", m.file or "my_servo.xml", not m.file), ("from_model", m.from_model, False)],
        "variant": _variant_rows(exp.variant),
        "metrics": metric_rows(exp.metrics),
    }  # fmt: skip
    if exp.bench is not None:
        sections["bench"] = bench_rows(exp.bench)
    if exp.identified is not None:
        i = exp.identified
        sections["identified"] = [("logs", i.logs, False), ("model", i.model, False),
                                  ("heldout_mae", i.heldout_mae, False), ("folds", i.folds, False)]  # fmt: skip
    lines = [
        "# smc-mujoco experiment: one design, checked in both engines. SI units throughout.",
        "# Lines starting with '# key =' are examples: remove the '# ' to use them.",
    ]
    for table, rows in sections.items():
        lines.append("")
        lines.append(f"[{table}]")
        for key, value, commented in rows:
            assignment = f"{'# ' if commented else ''}{key} = {toml_value(value)}"
            lines.append(f"{assignment:<40}  # {KEYS[table][key]}")
    return "\n".join(lines) + "\n"
