"""Proofs of the sets' invariance by interval branch and bound, counterexamples, and the critical gain.

For each set the design relies on (Gamma and Δδ for the atan law, Theta and Omega for sgn) the
conditions that :mod:`smc_mujoco.theory.invariance` samples are proved here for the continuous-time
closed loop: on every s face, ``side s' < 0`` for every point of the face, every reference phase
t in [0, 1] (the period of Eq. 29) and every plant of the uncertainty box, the parameters taken as
intervals (:mod:`smc_mujoco.theory.intervals`); on the e1 faces, Eq. 23 exactly
(:mod:`smc_mujoco.theory.regions`).

Branch and bound over (e1, t): a box is certified when the arb lower bound of its margin is > 0, and
split (along the coordinate whose width costs the most) otherwise. A float pre-screen over the box's
32 vertex plants proposes the worst point first; a proposed point becomes a counterexample only when
the arb evaluation at that point, phase and plant proves the margin negative.

Verdicts: ``proved`` (every box certified; ``margin`` the smallest proven bound, N m), ``falsified``
(a checked point), ``undecided`` (the budget of box evaluations ran out; ``uncovered`` is the fraction
of the face's (e1, t) area left unproved).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field

import numpy as np

from smc_mujoco.errors import UsageError, require_choice
from smc_mujoco.sim.scenario import Scenario
from smc_mujoco.theory.intervals import CONVENTIONS, Face, Law, Plants, box_bound, float_margin, point_margin, upper
from smc_mujoco.theory.regions import ExactSet, exact_sets, faces_of, kinematic_proofs, plants_of

#: Box evaluations allowed per face by default.
DEFAULT_BUDGET = 20000
#: Initial cut of the period into phase boxes.
N_PHASE0 = 32


@dataclass(frozen=True)
class Counterexample:
    """A point of a face where the condition fails, proved with intervals.

    Attributes:
        e1, e2: the point, rad and rad/s; t: the reference phase, s.
        plant: the plant (a vertex of the box), SI units.
        margin_upper: an upper bound of the margin there, N m (< 0).
    """

    e1: float
    e2: float
    t: float
    plant: dict[str, float]
    margin_upper: float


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
    """The verdict on one set: every s face and the kinematic conditions."""

    exact: ExactSet
    verdict: str
    faces: list[FaceProof]
    kinematic: list
    margin: float
    seconds: float

    @property
    def name(self) -> str:
        """The set's name."""
        return self.exact.name

    def summary(self) -> dict[str, object]:
        """verdict, margin (N m), boxes, seconds, and the counterexample if any."""
        ce = next((f.counterexample for f in self.faces if f.counterexample is not None), None)
        return {
            "verdict": self.verdict, "margin": self.margin, "boxes": sum(len(f.boxes) for f in self.faces),
            "seconds": self.seconds, "uncovered": max((f.uncovered for f in self.faces), default=0.0),
            "counterexample": dataclasses.asdict(ce) if ce else None,
        }  # fmt: skip


@dataclass(frozen=True)
class Certification:
    """All sets of one scenario's design."""

    scenario: str
    law: Law
    convention: str
    plants: Plants
    sets: list[SetProof] = field(default_factory=list)
    replay: dict[str, object] | None = None

    def as_dict(self) -> dict[str, object]:
        """Verdicts for JSON (the boxes are in the certificate file, not here)."""
        return {
            "scenario": self.scenario, "law": dataclasses.asdict(self.law), "convention": self.convention,
            "convention_text": CONVENTIONS[self.convention], "plants": self.plants.bounds,
            "sets": {s.name: s.summary() for s in self.sets}, "replay": self.replay,
        }  # fmt: skip


def law_of(sc: Scenario) -> Law:
    """The scenario's controller as the prover sees it."""
    return Law(sc.law, sc.k, sc.gamma, sc.lam, sc.u_max)


def _vertices(plants: Plants, box_names: tuple[str, ...]) -> list[dict[str, float]]:
    """The box's corner plants at the float box's own edges (plants the simulations can run)."""
    import itertools

    out = []
    for corner in itertools.product((0, 1), repeat=len(box_names)):
        p = {n: 0.5 * (lo + hi) for n, (lo, hi) in plants.bounds.items()}
        for n, c in zip(box_names, corner, strict=True):
            lo, hi = plants.bounds[n]
            p[n] = math.nextafter(hi, -math.inf) if c else math.nextafter(lo, math.inf)
        out.append(p)
    return out


def _search(face: Face, law: Law, vertices: list[dict[str, float]], *, refine: bool = True):
    """The float pre-screen: the worst (margin, e1, t, plant) over a grid of the face and the vertices."""
    from scipy.optimize import minimize

    u = float(law.torque(face.c, face.approach).mid())
    e1 = np.linspace(face.e1[0], face.e1[1], 41)[:, None]
    t = np.linspace(0.0, 1.0, 4001)[None, :]
    best = (math.inf, 0.0, 0.0, vertices[0])
    for p in vertices:
        m = float_margin(e1, t, face, law, p, u)
        j = int(np.argmin(m))
        if m.flat[j] < best[0]:
            best = (float(m.flat[j]), float(e1[j // t.size, 0]), float(t[0, j % t.size]), p)
    if refine:
        m0, x0, t0, p = best
        lo, hi = face.e1

        def f(z):
            return float(float_margin(np.clip(z[0], lo, hi), np.clip(z[1], 0.0, 1.0), face, law, p, u))

        r = minimize(f, [x0, t0], method="Nelder-Mead", options={"xatol": 1e-13, "fatol": 1e-12, "maxiter": 800})
        if r.fun < m0:
            best = (float(r.fun), float(np.clip(r.x[0], lo, hi)), float(np.clip(r.x[1], 0.0, 1.0)), p)
    return best


def _check_point(face: Face, law: Law, e1: float, t: float, plant: dict[str, float]) -> Counterexample | None:
    """The point as a counterexample when arb proves its margin < 0 (None otherwise)."""
    m = point_margin(e1, t, plant, face, law)
    hi = upper(m)
    if hi < 0:
        e2 = float(face.c) - law.lam * e1
        return Counterexample(e1=e1, e2=e2, t=t, plant=dict(plant), margin_upper=hi)
    return None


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
    vertices = _vertices(plants, box_names)
    stacked = {n: np.array([p[n] for p in vertices]) for n in vertices[0]}
    u = float(law.torque(face.c, face.approach).mid())
    e1 = face.e1
    stack = [(e1[0], e1[1], i / N_PHASE0, (i + 1) / N_PHASE0) for i in range(N_PHASE0)][::-1]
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
        if m[j] < 0 and (ce := _check_point(face, law, mid_e, mid_t, vertices[j])) is not None:
            return FaceProof(face, "falsified", math.nan, done, evaluated, 1.0, ce)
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
    m0, x0, t0, p0 = _search(face, law, vertices)
    if m0 < 0 and (ce := _check_point(face, law, x0, t0, p0)) is not None:
        return FaceProof(face, "falsified", math.nan, done, evaluated, 1.0, ce)
    area = e1[1] - e1[0]
    left = sum((b - a) * (d - c) for a, b, c, d in stack) / area if area > 0 else 0.0
    return FaceProof(face, "undecided", min((x[4] for x in done), default=math.nan), done, evaluated, left)


def prove_set(
    st: ExactSet, law: Law, plants: Plants, *, convention: str = "eq27", budget: int = DEFAULT_BUDGET,
    box_names: tuple[str, ...] = (),
) -> SetProof:  # fmt: skip
    """Every condition of one set: its s faces (branch and bound) and its e1 faces (exact)."""
    t0 = time.perf_counter()
    faces = [
        prove_face(f, law, plants, convention=convention, budget=budget, box_names=box_names) for f in faces_of(st)
    ]
    kin = kinematic_proofs(st)
    verdicts = [f.verdict for f in faces] + ["proved" if k.proved else "falsified" for k in kin]
    verdict = "falsified" if "falsified" in verdicts else ("undecided" if "undecided" in verdicts else "proved")
    margin = min((f.margin for f in faces if f.verdict == "proved"), default=math.nan)
    return SetProof(st, verdict, faces, kin, margin, time.perf_counter() - t0)


def certify(
    scenario: Scenario, *, convention: str = "eq27", budget: int = DEFAULT_BUDGET, only: tuple[str, ...] = (),
    say=None,
) -> Certification:  # fmt: skip
    """Prove (or falsify) every set of the scenario's design over its uncertainty box.

    Args:
        scenario: controller and case (the sets, Eq. 11-17, 34); its box is the parameter region.
        convention: friction at v = 0, one of :data:`~smc_mujoco.theory.intervals.CONVENTIONS`.
        budget: box evaluations per face.
        only: names of the sets to prove (default: all of the case's).
        say: a function of one string for progress (None: silent).
    """
    require_choice("convention", convention, CONVENTIONS)
    if not (isinstance(budget, int) and budget >= 1):
        raise UsageError(f"budget={budget!r} must be an integer >= 1 (box evaluations per face)")
    sets = [s for s in exact_sets(scenario) if not only or s.name in only]
    if not sets:
        raise UsageError(f"scenario {scenario.name!r} has no design case, so no invariant sets to prove")
    law, plants = law_of(scenario), plants_of(scenario.box)
    proofs = []
    for st in sets:
        if say:
            say(f"{st.name}: {len(faces_of(st))} s face(s), budget {budget} boxes each")
        proofs.append(prove_set(st, law, plants, convention=convention, budget=budget, box_names=scenario.box.varying))
        if say:
            say(f"{st.name}: {proofs[-1].verdict} in {proofs[-1].seconds:.2f} s")
    return Certification(scenario.name, law, convention, plants, proofs)


def replay(scenario: Scenario, set_name: str, ce: Counterexample, *, duration: float = 2.0) -> dict[str, object]:
    """Run the counterexample's plant in the ODE and say whether the run leaves the set.

    simulate starts every run at reference phase 0, not at the point's phase t, so the run starts at the
    point itself (a closed face belongs to the set) and, if that run stays inside, from the origin.

    Returns:
        ``{"command", "left", "first_exit", "min_margin", "e0"}`` of the first start that leaves (or the last).
    """
    from smc_mujoco.servo.params import PARAM_NAMES
    from smc_mujoco.sim import engines
    from smc_mujoco.theory.sets import set_verdict, sets_for

    plant = scenario.plant.replace(**{n: ce.plant[n] for n in PARAM_NAMES})
    out: dict[str, object] = {}
    for e0 in ((ce.e1, ce.e2), (0.0, 0.0)):
        sc = scenario.replace(plant=plant, e0=e0, duration=duration)
        traj = engines.simulate(sc, engine="ode")
        st = next(s for s in sets_for(sc) if s.name == set_name)
        v = set_verdict(traj, st)
        params = " ".join(f"--param {n}={ce.plant[n]!r}" for n in PARAM_NAMES)
        law = f"--k {scenario.k!r}" + (f" --gamma {scenario.gamma!r}" if scenario.law != "sgn" else "")
        start = f"--e0 {e0[0]!r},{e0[1]!r} --duration {duration:g}"
        cmd = f"smc-mujoco simulate --scenario {scenario.name} {law} {params} {start}"
        out = {"command": cmd, "left": not v["inside"], "first_exit": v["first_exit"], "min_margin": v["min_margin"],
               "e0": list(e0)}  # fmt: skip
        if out["left"]:
            break
    return out
