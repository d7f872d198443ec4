"""Experiment files: one TOML file describes a whole design (plant, box, controller, reference, start, run, model).

:func:`read_experiment` turns a file into an :class:`Experiment` (the :class:`~smc_mujoco.servo.scenario.Scenario`
to run, its uncertainty box, the reference, the starts, the run options and the model file), computing
``k = "design"`` / ``gamma = "design"`` with the rules of Appendix A (case A), Appendix B (case B) and
Eq. 35 (case C) over the experiment's own box, lambda, e_per and reference bounds.
:func:`experiment_to_toml` writes an experiment back, a comment beside every key; :func:`template` is
that text for the paper's A-origin. The tables and keys are listed in
:data:`smc_mujoco.sim.experiment_schema.KEYS`.
"""

from __future__ import annotations

import dataclasses
import os
import re
import shlex
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from smc_mujoco.errors import UsageError, unreadable_value
from smc_mujoco.servo.moves import MOVE_KINDS, reference_from_params
from smc_mujoco.servo.names import FRICTION_MODES
from smc_mujoco.servo.params import NOMINAL, PARAM_NAMES, UNCERTAIN_NAMES, ServoParams, UncertaintyBox
from smc_mujoco.servo.references import Reference, make_reference
from smc_mujoco.servo.scenario import Scenario
from smc_mujoco.sim.bench.spec import BenchSpec, IdentifiedSpec, optional_tables
from smc_mujoco.sim.experiment_schema import (
    KEYS,
    RUN_ENGINES,
    START_SETS,
    ControllerSpec,
    ModelSpec,
    ReferenceSpec,
    RunSpec,
    StartSpec,
    Table,
    default_name,
)  # fmt: skip
from smc_mujoco.sim.experiment_tables import none_word, read_controller, read_reference, read_variant
from smc_mujoco.sim.experiment_writer import experiment_to_toml
from smc_mujoco.sim.servo_metrics import MetricBounds

if TYPE_CHECKING:  # mujoco is loaded only when a model file is read
    from smc_mujoco.sim.mujoco.physics import ModelPhysics
    from smc_mujoco.sim.variants.variant import Variant

#: The law each design case's rule is written for (Appendix A: atan, Appendix B: sgn, Eq. 35: atan).
CASE_LAWS: dict[str, str] = {"A": "atan", "B": "sgn", "C": "atan"}
#: The design e(0) of a scenario whose case has none (case A, no case): the Scenario's default.
_PAPER_DESIGN_E0: tuple[float, float] = Scenario.__dataclass_fields__["design_e0"].default


@dataclass(frozen=True)
class Gains:
    """Gains from a design case's rule, with the reference bounds that entered h.

    Attributes:
        case: "A", "B" or "C".
        h: the bound of Eq. 6 over the box (Eq. A-1 with the reference's bounds), N m.
        k_bound: the smallest admissible gain of the rule, N m.
        k: the gain, N m (rounded up to 2 significant digits: the paper's 42, 45, 57).
        gamma: slope of the atan law (Eq. 20), s/rad; NaN for case B.
        delta: boundary layer lambda e_per (Eq. 24), rad/s; NaN for case B.
        vd_max: max |v_d| used in h, rad/s.
        ad_max: max |a_d| used in h, rad/s^2.
    """

    case: str
    h: float
    k_bound: float
    k: float
    gamma: float
    delta: float
    vd_max: float
    ad_max: float


def designed_gains(
    case: str, *, box: UncertaintyBox, lam: float, e_per: float, beta: float, alpha: float,
    e0: tuple[float, float], reference_bounds: tuple[float, float],
) -> Gains:  # fmt: skip
    """The gain rule of case A (App. A), B (App. B) or C (Eq. 35) with the reference's bounds:
    :func:`smc_mujoco.theory.design.design_case`, its numbers as :class:`Gains`.

    Args:
        case: "A", "B" or "C".
        box: uncertainty box.
        lam: slope of s, 1/s.
        e_per: permissible |e1| (Eq. 24), rad.
        beta: factor of Eq. 19 (> 1).
        alpha: margin of Eq. 18 (>= 1).
        e0: initial error for Theta (cases B, C), (rad, rad/s).
        reference_bounds: (max |v_d|, max |a_d|) of the reference, (rad/s, rad/s^2).
    """
    from smc_mujoco.theory.design import design_case

    d = design_case(
        case, box=box, lam=lam, e_per=e_per, beta=beta, alpha=alpha, e0=e0, reference_bounds=reference_bounds
    )
    return Gains(case, d.h, d.k_bound, d.k, d.gamma, d.delta, *reference_bounds)


@dataclass(frozen=True, eq=False)
class Experiment:
    """A whole design as an experiment file states it, and the scenario it makes.

    Attributes:
        plant: the [plant] table (Table 1 for the keys it leaves out), before the model file's values.
        box: the uncertainty box about :attr:`scenario`'s plant.
        controller: the [controller] table as given (``"design"`` kept).
        reference: the [reference] table.
        start: the [start] table.
        run: the [run] table.
        model: the [model] table.
        scenario: the closed loop to run (its plant takes J, sigma, Fc from the model when ``from_model``;
            its gains are the designed ones where the file says ``"design"``).
        signal: the desired trajectory built from :attr:`reference`.
        gains: the design rule's numbers when k or gamma is ``"design"``; None otherwise.
        physics: the model file's physics when ``from_model``; None otherwise.
        variant: the [variant] table's plant variant (motor lag, gear, shaft, gravity, sensors, LuGre,
            super-twisting); None when the table gives no field (the servo of Eq. 26).
        base_dir: folder that relative file names in the experiment refer to.
        source: where the experiment came from (a file name), for messages.
        bench: the [bench] table (a measured bench to identify); None without one.
        identified: the [identified] table (where an identified plant came from); None without one.
        metrics: the [metrics] table (bounds on the servo metrics of a step or a move); None without one.
    """

    plant: ServoParams
    box: UncertaintyBox
    controller: ControllerSpec
    reference: ReferenceSpec
    start: StartSpec
    run: RunSpec
    model: ModelSpec
    scenario: Scenario
    signal: Reference
    gains: Gains | None = None
    physics: ModelPhysics | None = None
    variant: Variant | None = None
    base_dir: Path = field(default=Path("."))
    source: str = "experiment"
    bench: BenchSpec | None = None
    identified: IdentifiedSpec | None = None
    metrics: MetricBounds | None = None

    @property
    def model_path(self) -> Path | None:
        """The model file, resolved against :attr:`base_dir`; None for the project's default model."""
        return self.base_dir / self.model.file if self.model.file else None

    def spec(self) -> tuple[object, ...]:
        """What the file states (tables only): two experiments with equal specs read from equal files."""
        return (self.plant, self.box, self.controller, self.reference, self.start, self.run, self.model, self.variant,
                self.bench, self.identified, self.metrics)  # fmt: skip

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Experiment) and self.spec() == other.spec() and self.scenario == other.scenario


def build_experiment(  # noqa: PLR0913 - public entry point, one parameter per table of the experiment file (see CONTRIBUTING.md)
    plant: ServoParams, box: UncertaintyBox, controller: ControllerSpec, reference: ReferenceSpec,
    start: StartSpec, run: RunSpec, model: ModelSpec, *, base_dir: Path = Path("."), source: str = "experiment",
    variant: Variant | None = None,
) -> Experiment:  # fmt: skip
    """Assemble an experiment from its tables: model physics, reference, designed gains, scenario.

    Args:
        plant: the [plant] values (the model file overrides J, sigma, Fc when ``model.from_model``).
        box: the [box] shape (rel, names, ranges); its nominal becomes the scenario's plant.
        controller, reference, start, run, model: the other tables.
        base_dir: folder for relative file names (the experiment file's folder).
        source: name for messages.
        variant: the [variant] table's variant (None: none).

    Raises:
        UsageError: a bad combination (a key the model also gives, "design" without its case, ...).
    """
    where = f"{source}:"
    physics = None
    effective = plant
    if model.from_model:
        if not model.file:
            raise UsageError(f"{where} [model] from_model = true needs [model] file (your MJCF)")
        from smc_mujoco.sim.mujoco.physics import read_servo_physics

        try:
            physics = read_servo_physics(base_dir / model.file)
        except UsageError as exc:
            raise UsageError(f"{where} [model] {exc}") from None
        effective = physics.servo_params(plant)
    try:
        box = dataclasses.replace(box, nominal=effective, follows_plant=False)
    except UsageError as exc:
        raise UsageError(f"{where} [box] {exc}") from None
    signal = _signal(reference, base_dir=base_dir, duration=run.duration, where=where)
    c = controller
    gains = None
    k, gamma = c.k, c.gamma
    # the design's e(0) (Omega and h of cases B, C): the file's, else where the run starts; case A has none
    design_e0 = c.design_e0 if c.design_e0 is not None else start.e0 if c.case in ("B", "C") else _PAPER_DESIGN_E0
    if "design" in (k, gamma):
        key = "k" if k == "design" else "gamma"
        if c.case not in CASE_LAWS:
            raise UsageError(f'{where} [controller] {key}="design" needs case A, B or C (App. A, App. B, Eq. 35)')
        if c.law != CASE_LAWS[c.case]:
            raise UsageError(
                f'{where} [controller] {key}="design" with case {c.case} needs law="{CASE_LAWS[c.case]}", not "{c.law}"'
            )
        if gamma == "design" and c.case == "B":
            raise UsageError(f'{where} [controller] gamma="design" has no rule in case B (the sgn law has no gamma)')
        gains = designed_gains(
            c.case, box=box, lam=c.lam, e_per=c.e_per, beta=c.beta, alpha=c.alpha, e0=design_e0,
            reference_bounds=signal.bounds(),
        )  # fmt: skip
        k = gains.k if k == "design" else k
        gamma = gains.gamma if gamma == "design" else gamma
    if c.law == "sgn" and gamma == "design":
        gamma = 0.0
    try:
        scenario = Scenario(
            name=run.name, case=c.case, law=c.law, k=k, gamma=gamma, e0=start.e0, plant=effective, lam=c.lam,
            duration=run.duration, u_max=c.u_max, sample_rate=c.sample_rate, box=box, reference=signal,
            e_per=c.e_per, design_e0=design_e0, discretization=c.discretization,
            origin=f"--config {shlex.quote(source)}",
        )  # fmt: skip
    except UsageError as exc:
        raise UsageError(f"{where} {exc}") from None
    if variant is not None and variant.law == "super-twisting" and c.discretization == "implicit":
        raise UsageError(f"{where} discretization='implicit' has no form for the super-twisting law; allowed: sgn, sat")
    return Experiment(
        plant=plant, box=box, controller=controller, reference=reference, start=start, run=run, model=model,
        scenario=scenario, signal=signal, gains=gains, physics=physics, variant=variant, base_dir=base_dir,
        source=source,
    )  # fmt: skip


def _signal(reference: ReferenceSpec, *, base_dir: Path, duration: float, where: str) -> Reference:
    """The [reference] table's x_d(t), checked to cover the run's ``duration`` (s)."""
    ref_file = str(base_dir / reference.file) if reference.kind == "file" else None
    try:
        if reference.kind in MOVE_KINDS:
            signal = reference_from_params(reference.kind, dict(reference.params))
        else:
            signal = make_reference(
                reference.kind, amplitude=reference.amplitude, frequency=reference.frequency,
                offset=reference.offset, file=ref_file, phase=reference.phase,
            )  # fmt: skip
        signal.covers(duration)
    except UsageError as exc:
        raise UsageError(f"{where} [reference] {exc}") from None
    return signal


def _syntax_error(source: str, text: str, exc: tomllib.TOMLDecodeError) -> UsageError:
    """``FILE:LINE:COLUMN: message`` from tomllib's "message (at line L, column C)"."""
    msg = str(exc)
    m = re.search(r"\s*\(at line (\d+), column (\d+)\)$", msg)
    if m:
        return UsageError(f"{source}:{m[1]}:{m[2]}: {msg[: m.start()]} (TOML syntax)")
    m = re.search(r"\s*\(at end of document\)$", msg)
    lines = text.split("\n")
    if m:
        return UsageError(f"{source}:{len(lines)}:{len(lines[-1]) + 1}: {msg[: m.start()]} (TOML syntax)")
    return UsageError(f"{source}:1:1: {msg} (TOML syntax)")


def parse_experiment(text: str, *, source: str = "experiment", base_dir: Path = Path(".")) -> Experiment:
    """An experiment from TOML text (see :func:`read_experiment`).

    Args:
        text: the TOML document.
        source: its name for messages (the file name).
        base_dir: folder relative file names refer to.
    """
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise _syntax_error(source, text, exc) from None
    except (RecursionError, ValueError) as exc:  # arrays nested past the recursion limit, a 4301-digit integer
        raise UsageError(f"{source}: {unreadable_value(exc)} (TOML)") from None
    tables = ", ".join(f"[{t}]" for t in KEYS)
    for name, value in doc.items():
        if name not in KEYS:
            if isinstance(value, dict):
                raise UsageError(f"{source}: table [{name}] is not known; allowed: {tables}")
            raise UsageError(f"{source}: key {name!r} is outside a table; put it in one of {tables}")
    t = {name: Table(source, name, doc.get(name, {})) for name in KEYS}

    p = t["plant"]
    values = {n: p.number(n, getattr(NOMINAL, n)) for n in PARAM_NAMES}
    try:
        plant = NOMINAL.replace(**values)
    except UsageError as exc:
        raise UsageError(f"{source}: [plant] {exc}") from None

    b = t["box"]
    ranges = {n: b.pair(n, None, "[lower, upper]") for n in PARAM_NAMES if n in b}
    rel, vary = b.number("rel", 0.2, low=0.0, high=1.0), b.names("vary", UNCERTAIN_NAMES, PARAM_NAMES)
    try:
        box = UncertaintyBox(nominal=plant, rel=rel, names=vary, ranges=ranges)
    except UsageError as exc:
        raise UsageError(f"{source}: [box] {exc}") from None

    controller = read_controller(t["controller"])
    reference, metrics = read_reference(t["reference"], t["metrics"], source)

    s = t["start"]
    start = StartSpec(
        e0=s.pair("e0", (0.0, 0.0), "[e1, e2] (rad, rad/s)"), set=s.choice("set", "", START_SETS),
        n=s.integer("n", 1, low=1), seed=s.integer("seed", 0, low=0),
    )  # fmt: skip
    for key in ("n", "seed"):
        if key in s and not start.set:
            raise UsageError(f"{source}: [start] {key} applies to starts drawn in a set; give set too")

    u = t["run"]
    run = RunSpec(
        name=u.plain_name("name", default_name(source)),
        duration=u.number("duration", 5.0, low=0.0, strict=True),
        friction=u.choice("friction", "callback", FRICTION_MODES), engine=u.choice("engine", "both", RUN_ENGINES),
        dt=none_word(u.number("dt", "auto", low=0.0, strict=True, words=("auto",))),
        tail_from=u.number("tail_from", 1.0, low=0.0),
    )  # fmt: skip

    m = t["model"]
    model = ModelSpec(file=m.text("file", ""), from_model=m.flag("from_model", False))
    if model.from_model:
        given = [n for n in ("J", "sigma", "Fc") if n in p]
        if given:
            raise UsageError(
                f"{source}: [plant] {', '.join(given)} given while [model] from_model = true reads J, sigma, Fc "
                "from the model; remove one of them"
            )
    variant = read_variant(t["variant"], source)
    exp = build_experiment(plant, box, controller, reference, start, run, model, base_dir=base_dir, source=source,
                           variant=variant)  # fmt: skip
    extra = {**optional_tables(doc, t), "metrics": metrics}  # [bench], [identified], [metrics]
    return dataclasses.replace(exp, **extra) if any(v is not None for v in extra.values()) else exp


def read_experiment(path: str | os.PathLike[str]) -> Experiment:
    """Read an experiment file; relative file names in it refer to its folder.

    Raises:
        UsageError: a missing file, a TOML syntax error (``FILE:LINE:COLUMN: message``), an unknown table or
            key (named, with the allowed ones), a wrong type or a value out of range (key, value, what is
            allowed), or a referenced file (model, profile) that is missing or bad.
    """
    p = Path(path)
    if not p.is_file():
        raise UsageError(f"experiment file {str(p)!r} does not exist; write one with smc-mujoco init {p.name}")
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise UsageError(f"experiment file {str(p)!r} cannot be read: {exc}") from None
    return parse_experiment(text, source=str(p), base_dir=p.parent)


def paper_experiment(name: str = "A-origin") -> Experiment:
    """The experiment of one of the paper's scenarios (:data:`smc_mujoco.servo.scenario.SCENARIOS`)."""
    from smc_mujoco.servo.scenario import get_scenario
    from smc_mujoco.theory.design import DEFAULT_ALPHA

    sc = get_scenario(name)
    box = UncertaintyBox(nominal=sc.plant, rel=sc.box.rel, names=sc.box.names, ranges=sc.box.ranges)
    own = sc.case in ("B", "C") and sc.design_e0 != sc.e0  # B-2, B-3 start on Omega's edge, made for (0.035, 0)
    controller = ControllerSpec(
        case=sc.case, law=sc.law, k=sc.k, gamma=sc.gamma, lam=sc.lam, u_max=sc.u_max, sample_rate=sc.sample_rate,
        e_per=sc.e_per, beta=1.25, alpha=DEFAULT_ALPHA, design_e0=sc.design_e0 if own else None,
        discretization=sc.discretization,
    )  # fmt: skip
    run = RunSpec(name=sc.name, duration=sc.duration)
    return build_experiment(sc.plant, box, controller, ReferenceSpec(), StartSpec(e0=sc.e0), run, ModelSpec())


def template() -> str:
    """The experiment file :command:`smc-mujoco init` writes: the paper's A-origin, every key commented."""
    return experiment_to_toml(paper_experiment("A-origin"))
