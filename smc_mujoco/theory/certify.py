"""Proofs of the sets' invariance by interval branch and bound, counterexamples, and the critical gain.

For each set the design relies on (Gamma and Δδ for the atan law, Theta and Omega for sgn) the
conditions that :mod:`smc_mujoco.theory.invariance` samples are proved here for the continuous-time
closed loop: on every s face, ``side s' < 0`` for every point of the face, every reference phase
t of the reference's domain (one period of Eq. 29 or of a sine, the whole of a profile;
:mod:`smc_mujoco.theory.enclosures`) and every plant of the uncertainty box, the parameters taken as
intervals (:mod:`smc_mujoco.theory.intervals`); on the e1 faces, Eq. 23 exactly
(:mod:`smc_mujoco.theory.regions`). The faces come from the set's definition for every law: a one-sided
Theta's closed face s = 0 too (:func:`~smc_mujoco.theory.regions.faces_of`).

Branch and bound over (e1, t): a box is certified when the arb lower bound of its margin is > 0, and
split (along the coordinate whose width costs the most) otherwise. A float pre-screen over the box's
32 vertex plants proposes the worst point first; a proposed point becomes a counterexample only when
the arb evaluation at that point, phase and plant proves the margin negative.

Verdicts: ``proved`` (every box certified; ``margin`` the smallest proven bound, N m), ``falsified``
(a checked point), ``undecided`` (the budget of box evaluations ran out; ``uncovered`` is the fraction
of the face's (e1, t) area left unproved), ``not covered`` (the run's model lies outside the proof's:
the reason is given). A "proved" says what it covers (:func:`coverage`).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field

import numpy as np

from smc_mujoco.errors import UsageError, require_choice
from smc_mujoco.servo.scenario import Scenario
from smc_mujoco.theory.counterexamples import Counterexample, box_vertices, check_point, float_search, worst_point
from smc_mujoco.theory.enclosures import RefEnclosure, enclosure_of
from smc_mujoco.theory.intervals import (
    CONVENTIONS,
    PAPER_ENCLOSURE,
    Face,
    Law,
    Plants,
    box_bound,
    float_margin,
)  # fmt: skip
from smc_mujoco.theory.regions import ExactSet, exact_sets, faces_of, kinematic_proofs, plants_of

#: Box evaluations allowed per face by default.
DEFAULT_BUDGET = 20000
#: Initial cut of the period into phase boxes.
N_PHASE0 = 32


@dataclass(frozen=True)
class FaceProof:
    """The verdict on one face.

    Attributes:
        face: the face's name; side, c: its side and level (rad/s, as a float).
        verdict: "proved", "falsified" or "undecided".
        margin: smallest proven lower bound of the margin over the certified boxes, N m.
        boxes: the certified boxes ``(e1_lo, e1_hi, t_lo, t_hi, bound)`` (rad, rad, s, s, N m).
        evaluated: boxes evaluated; uncovered: fraction of the face's area not certified.
        counterexample: the checked point when falsified.
    """

    face: Face
    verdict: str
    margin: float
    boxes: list[tuple[float, float, float, float, float]]
    evaluated: int
    uncovered: float
    counterexample: Counterexample | None = None


@dataclass(frozen=True)
class SetProof:
    """The verdict on one set: every s face and the kinematic conditions.

    Attributes:
        exact: the set.
        verdict: "proved", "falsified", "undecided" or "not covered" (the proof's model does not contain the
            run's: a variant's extra state, a sampled controller past the proved hold period, another friction).
        faces: the s faces' proofs.
        kinematic: the e1 faces' proofs.
        margin: the smallest proven margin, N m (NaN unless proved).
        seconds: wall time.
        covers: what a "proved" covers, in words (the region, the phases, the controller).
        reason: why the verdict is "not covered" ("" otherwise).
    """

    exact: ExactSet
    verdict: str
    faces: list[FaceProof]
    kinematic: list
    margin: float
    seconds: float
    covers: str = ""
    reason: str = ""

    @property
    def name(self) -> str:
        """The set's name."""
        return self.exact.name

    @property
    def counterexample(self) -> Counterexample | None:
        """The first checked counterexample of its s faces (None: none; a failed e1 face, Eq. 23, has none).

        A caller that runs engines replays it (:func:`smc_mujoco.studies.replay.replay`); the proof runs none.
        """
        return next((f.counterexample for f in self.faces if f.counterexample is not None), None)

    def summary(self) -> dict[str, object]:
        """verdict, margin (N m), boxes, seconds, what it covers, and the counterexample or the reason if any."""
        ce = self.counterexample
        return {
            "verdict": self.verdict, "margin": self.margin, "boxes": sum(len(f.boxes) for f in self.faces),
            "seconds": self.seconds, "uncovered": max((f.uncovered for f in self.faces), default=0.0),
            "counterexample": dataclasses.asdict(ce) if ce else None, "covers": self.covers, "reason": self.reason,
        }  # fmt: skip


@dataclass(frozen=True)
class Certification:
    """All sets of one scenario's design.

    Attributes:
        scenario: its name; law: the controller; convention: the friction at v = 0; plants: the box.
        sets: one proof per set.
        ref: the reference the proofs cover (its phases, its record for the certificate).
        sample_period: the zero-order-hold period the proofs are for, s (None: the continuous controller).
        implicit_nominal_J: the nominal inertia of an implicit sampled law the proofs are for, kg m^2 (None:
            the explicit law).
    """

    scenario: str
    law: Law
    convention: str
    plants: Plants
    sets: list[SetProof] = field(default_factory=list)
    ref: RefEnclosure = field(default=PAPER_ENCLOSURE)
    sample_period: float | None = None
    implicit_nominal_J: float | None = None

    def as_dict(self) -> dict[str, object]:
        """Verdicts for JSON (the boxes are in the certificate file, not here)."""
        return {
            "scenario": self.scenario, "law": dataclasses.asdict(self.law), "convention": self.convention,
            "convention_text": CONVENTIONS[self.convention], "plants": self.plants.bounds,
            "reference": self.ref.record(), "reference_text": self.ref.describe(),
            "sample_period": self.sample_period, "sets": {s.name: s.summary() for s in self.sets},
            "discretization": "explicit" if self.implicit_nominal_J is None else "implicit",
        }  # fmt: skip


def law_of(sc: Scenario) -> Law:
    """The scenario's controller as the prover sees it."""
    return Law(sc.law, sc.k, sc.gamma, sc.lam, sc.u_max)


def prove_face(
    face: Face, law: Law, plants: Plants, *, convention: str = "eq27", budget: int = DEFAULT_BUDGET,
    box_names: tuple[str, ...] = (),
) -> FaceProof:  # fmt: skip
    """Branch and bound on one face (see the module docstring).

    Args:
        face: the face, with its e1 extent.
        law: the controller.
        plants: the plant box (outward-rounded intervals).
        convention: the friction at v = 0 ("eq27" or "stick").
        budget: largest number of box evaluations.
        box_names: the parameters that vary (their vertices seed the counterexample search).

    Returns:
        the face's verdict with its certified boxes.
    """
    vertices = box_vertices(plants, box_names)
    stacked = {n: np.array([p[n] for p in vertices]) for n in vertices[0]}
    u = float(law.torque(face.c, face.approach).mid())
    e1 = face.e1
    stack = [(e1[0], e1[1], c, d) for c, d in face.ref.cuts(N_PHASE0)][::-1]
    done: list[tuple[float, float, float, float, float]] = []
    evaluated = 0
    while stack and evaluated < budget:
        a, b, c, d = stack.pop()
        bb = box_bound((a, b), (c, d), face, law, plants, convention)
        evaluated += 1
        if bb.bound > 0:
            done.append((a, b, c, d, bb.bound))
            continue
        mid_e, mid_t = 0.5 * (a + b), 0.5 * (c + d)
        # the pre-screen: the box's centre at every vertex plant, in floats; only arb may confirm it
        m = float_margin(np.array(mid_e), np.array(mid_t), face, law, stacked, u)
        j = int(np.argmin(m))
        if m[j] < 0 and (ce := check_point(face, law, mid_e, mid_t, vertices[j])) is not None:
            return FaceProof(face, "falsified", math.nan, done, evaluated, 1.0, worst_point(face, law, vertices, ce))
        split_e = bb.spread_e1 >= bb.spread_t
        if split_e and a < mid_e < b:
            stack += [(mid_e, b, c, d), (a, mid_e, c, d)]
        elif c < mid_t < d:
            stack += [(a, b, mid_t, d), (a, b, c, mid_t)]
        elif a < mid_e < b:
            stack += [(mid_e, b, c, d), (a, mid_e, c, d)]
        else:  # a box one float wide in each coordinate that still does not prove: leave it open
            stack.insert(0, (a, b, c, d))
            break
    if not stack:
        return FaceProof(face, "proved", min(x[4] for x in done), done, evaluated, 0.0)
    # not proved within the budget: a global search for the worst point before saying undecided
    m0, x0, t0, p0 = float_search(face, law, vertices)
    if m0 < 0 and (ce := check_point(face, law, x0, t0, p0)) is not None:
        return FaceProof(face, "falsified", math.nan, done, evaluated, 1.0, ce)
    area = (e1[1] - e1[0]) * (face.t[1] - face.t[0])
    left = sum((b - a) * (d - c) for a, b, c, d in stack) / area if area > 0 else 0.0
    return FaceProof(face, "undecided", min((x[4] for x in done), default=math.nan), done, evaluated, left)


def prove_set(
    st: ExactSet, law: Law, plants: Plants, *, convention: str = "eq27", budget: int = DEFAULT_BUDGET,
    box_names: tuple[str, ...] = (), ref: RefEnclosure = PAPER_ENCLOSURE,
) -> SetProof:  # fmt: skip
    """Every condition of one set: its s faces (branch and bound) and its e1 faces (exact).

    Args:
        st: the set; law: the controller; plants: the box; convention: the friction at v = 0.
        budget: box evaluations per face.
        box_names: the parameters that vary (their vertices seed the counterexample search).
        ref: the reference whose phases the faces span.
    """
    t0 = time.perf_counter()
    faces = [
        prove_face(f, law, plants, convention=convention, budget=budget, box_names=box_names)
        for f in faces_of(st, ref)
    ]
    kin = kinematic_proofs(st)
    verdicts = [f.verdict for f in faces] + ["proved" if k.proved else "falsified" for k in kin]
    verdict = "falsified" if "falsified" in verdicts else ("undecided" if "undecided" in verdicts else "proved")
    margin = min((f.margin for f in faces if f.verdict == "proved"), default=math.nan)
    return SetProof(st, verdict, faces, kin, margin, time.perf_counter() - t0, covers=coverage(st, ref, law))


def coverage(st: ExactSet, ref: RefEnclosure, law: Law, period: float | None = None) -> str:
    """What a proof of ``st`` covers, in words: the region (Gamma's strip clipped in e1), the phases, the controller."""
    reach = float(st.e1_reach())
    where = f"on |e1| <= {reach:.6g} rad (the strip is unbounded; beyond it unproved)" if st.e1_max is None else ""
    held = "the continuous controller" if period is None else f"the controller held over {period:.6g} s (zero-order)"
    limit = f", |u| <= {law.u_max:g} N m" if math.isfinite(law.u_max) else ""
    return ", ".join(x for x in (where, ref.describe(), held + limit, "every plant of the box") if x)


#: Friction modes whose law the proofs' model is: Eq. 27 (the ODE and MuJoCo's callback mode).
PROVED_FRICTION: tuple[str, ...] = ("callback",)


def certify(
    scenario: Scenario, *, convention: str = "eq27", budget: int = DEFAULT_BUDGET, only: tuple[str, ...] = (),
    say=None, friction: str = "callback", variant: str | None = None,
) -> Certification:  # fmt: skip
    """Prove (or falsify) every set of the scenario's design over its uncertainty box and its reference's phases.

    The proofs are of the closed loop of Eq. 26-30 with the scenario's law, gains, actuator limit and
    reference (Eq. 29, a sine or a profile, over :meth:`~smc_mujoco.theory.enclosures.RefEnclosure.domain`).
    What lies outside that model gets the verdict "not covered" with the reason, never "proved": a variant
    (``variant``: its extra state), a friction mode other than Eq. 27's (``friction``), a profile seen from a
    later time. A sampled controller (``scenario.sample_rate``) is proved with the band condition of
    :mod:`smc_mujoco.theory.sampled` at its own hold period, and "not covered" where that fails; an implicit
    one (``scenario.discretization``) with the band condition and the implicit torque saturated in the band
    (:func:`~smc_mujoco.theory.sampled.prove_held_implicit`), else "not covered".

    Args:
        scenario: controller, case (the sets, Eq. 11-17, 34), box, reference and sample rate.
        convention: friction at v = 0, one of :data:`~smc_mujoco.theory.intervals.CONVENTIONS`.
        budget: box evaluations per face.
        only: names of the sets to prove (default: all of the case's).
        say: a function of one string for progress (None: silent).
        friction: the friction mode the design is run with (:data:`PROVED_FRICTION` is covered).
        variant: the plant variant the design is run with (None: the servo of Eq. 26).
    """
    require_choice("convention", convention, CONVENTIONS)
    if not (isinstance(budget, int) and budget >= 1):
        raise UsageError(f"budget={budget!r} must be an integer >= 1 (box evaluations per face)")
    sets = [s for s in exact_sets(scenario) if not only or s.name in only]
    if not sets:
        raise UsageError(f"scenario {scenario.name!r} has no design case, so no invariant sets to prove")
    law, plants = law_of(scenario), plants_of(scenario.box)
    why = ""
    try:
        ref = enclosure_of(scenario.reference)
    except UsageError as exc:
        ref, why = PAPER_ENCLOSURE, str(exc)
    if variant is not None:
        why = f"the variant {variant!r} adds state (or dynamics) that the proof's model (Eq. 26-30) does not have"
    elif friction not in PROVED_FRICTION:
        why = f"friction {friction!r} is not Eq. 27's law (the proofs' model; the modes {', '.join(PROVED_FRICTION)})"
    period = None if scenario.sample_rate is None else 1.0 / scenario.sample_rate
    proofs = []
    for st in sets:
        t0 = time.perf_counter()
        if why:
            proofs.append(SetProof(st, "not covered", [], [], math.nan, 0.0, reason=why))
        elif period is not None and scenario.discretization == "implicit":
            from smc_mujoco.theory.sampled import prove_held_implicit

            proofs.append(prove_held_implicit(st, law, plants, ref, period, scenario.implicit_J, budget=budget))
        elif period is not None:
            from smc_mujoco.theory.sampled import prove_held

            proofs.append(prove_held(st, law, plants, ref, period, budget=budget))
        else:
            if say:
                say(f"{st.name}: {len(faces_of(st, ref))} s face(s), budget {budget} boxes each")
            proofs.append(prove_set(st, law, plants, convention=convention, budget=budget,
                                    box_names=scenario.box.varying, ref=ref))  # fmt: skip
        if say:
            say(f"{st.name}: {proofs[-1].verdict} in {time.perf_counter() - t0:.2f} s")
    implicit_J = scenario.implicit_J if period is not None and scenario.discretization == "implicit" else None
    return Certification(scenario.name, law, convention, plants, proofs, ref, period, implicit_J)
