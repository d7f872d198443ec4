"""The soundness property of the proofs: what `certify` says is what simulations of the same design show.

For one design (a :class:`~smc_mujoco.servo.scenario.Scenario` with a case), :func:`check_soundness` runs the
prover and then tries to contradict each verdict in the ODE:

* a set ``proved``: runs from starts in the set's closure (its corners, points on every face and inside),
  at the box's vertices and at random plants inside it, and at random phases of the reference (the
  reference seen from a random time, :func:`~smc_mujoco.servo.references.shifted`), must never leave
  the set by more than the step's own rounding. For Gamma, proved on ``|e1| <= extent`` only, a run must
  not leave the strip while its |e1| is still within the extent. A set with a sliding face (Theta under
  sgn) is left through that face by the discrete chatter of one step, ``h M`` with M the proven bound of
  |s'| (:func:`smc_mujoco.theory.sampled.drift_rate`): that much is allowed there;
* a set ``falsified``: the replay of its counterexample (from its point, phase and plant) must leave the
  set (a negative margin);
* ``undecided`` and ``not covered`` claim nothing and are not tested.

A contradiction is a proved set a run leaves, or a falsified one whose replay stays. The test suite runs
this over designs hypothesis draws (``tests/test_soundness.py``); ``scripts/soundness.py`` runs it over many
more and writes the table of docs/certify.md. :func:`random_design` draws a design from a numpy generator
for that script: a plant of any scale, a box, a law among atan, sat, tanh and sgn, gains near and below the
condition, a reference among Eq. 29, a sine, a recorded profile and a point-to-point move, e_per and lambda.
"""

from __future__ import annotations

import hashlib
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from smc_mujoco.servo.params import ServoParams, UncertaintyBox
from smc_mujoco.servo.references import PaperReference, ProfileReference, Reference, SineReference, shifted
from smc_mujoco.servo.scenario import Scenario
from smc_mujoco.theory.sets import EXIT_TOL, ErrorSet, sets_for

if TYPE_CHECKING:
    from smc_mujoco.theory.enclosures import RefEnclosure

#: Default horizon of a soundness run, s (every proof is of invariance for all t; a run tests a window).
DEFAULT_DURATION = 0.25


@dataclass(frozen=True)
class SetOutcome:
    """One set's verdict and what the simulations made of it.

    Attributes:
        name: the set; verdict: the prover's.
        runs: simulations run against it (0 for undecided / not covered).
        worst_margin: the smallest margin the runs reached (normalised as :meth:`ErrorSet.margin`); for a
            falsified set, the replay's (< 0: it left).
        tol: the margin below which a run counts as having left.
        contradiction: the runs contradict the verdict.
        detail: where (plant, start, phase) the worst run was.
    """

    name: str
    verdict: str
    runs: int
    worst_margin: float
    tol: float
    contradiction: bool
    detail: str = ""


@dataclass(frozen=True)
class SoundnessResult:
    """All sets of one design.

    Attributes:
        design: what was tried, in words; outcomes: one per set; seconds: wall time.
    """

    design: str
    outcomes: list[SetOutcome] = field(default_factory=list)
    seconds: float = 0.0

    @property
    def contradictions(self) -> int:
        """How many sets the simulations contradict."""
        return sum(o.contradiction for o in self.outcomes)


def _starts(st: ErrorSet, extent: float, rng: np.random.Generator, n: int) -> list[tuple[float, float]]:
    """Points of the set's closure: its four corners, a point on each face, ``n`` random ones; (e1, e2)."""
    a = st.e1_max if st.bounded else extent
    pts = [(-a, st.s_lo), (a, st.s_lo), (a, st.s_hi), (-a, st.s_hi)]
    pts += [(0.0, st.s_lo), (0.0, st.s_hi), (a, 0.5 * (st.s_lo + st.s_hi)), (-a, 0.5 * (st.s_lo + st.s_hi))]
    pts += [(float(rng.uniform(-a, a)), float(rng.uniform(st.s_lo, st.s_hi))) for _ in range(n)]
    return [(e1, s - st.lam * e1) for e1, s in pts]


def _plants(box: UncertaintyBox, rng: np.random.Generator, n: int) -> list[ServoParams]:
    return box.vertices() + box.sample(n, seed=int(rng.integers(1 << 31)))


class _Draws(NamedTuple):
    """What each set's runs draw: random interior plants, random starts, random phases, and their horizon, s."""

    n_plants: int
    n_starts: int
    n_phases: int
    duration: float


def _proved_outcome(sc: Scenario, st: ErrorSet, enc: RefEnclosure, rng: np.random.Generator, draws: _Draws, *,
                    extent: float, sliding_tol: float) -> SetOutcome:  # fmt: skip
    """Runs from the set's closure at vertices, interior plants and phases; the worst margin they reach.

    ``enc``: the certificate's reference enclosure (its source reference, domain, s, and whether it is periodic).
    """
    from smc_mujoco.sim import engines

    ref, domain, periodic = enc.source, enc.domain, enc.periodic
    n_plants, n_starts, n_phases, duration = draws
    plants = _plants(sc.box, rng, n_plants)
    starts = _starts(st, extent, rng, n_starts)
    t0, t1 = domain
    last = t1 if periodic else max(t0, t1 - duration)
    phases = [t0] + [float(rng.uniform(t0, last)) for _ in range(n_phases)]
    worst, where, runs, h = math.inf, "", 0, math.nan
    for phase in phases:
        r = shifted(ref, phase)
        batch = [
            sc.replace(plant=p, box=sc.box, e0=e0, reference=r, duration=duration, theta_e0=sc.theta_start,
                       name=f"p{i}")  # fmt: skip
            for i, (p, e0) in enumerate((p, e0) for p in plants for e0 in starts)
        ]
        tr = engines.simulate(batch, engine="ode", stride=1 if not st.bounded else 50, warn=False)
        h = tr.dt
        if st.bounded:
            m = st.stats_margin(tr.stats)
        else:  # Gamma: the strip's margin only while |e1| is inside the extent the proof covers
            inside = np.cumprod(np.abs(tr.e1) <= extent * (1 + EXIT_TOL), axis=1).astype(bool)
            mm = st.margin(tr.e1, tr.e2)
            m = np.where(inside, mm, np.inf).min(axis=1)
        runs += len(batch)
        j = int(np.argmin(m))
        if m[j] < worst:
            k, e = divmod(j, len(starts))
            worst, where = float(m[j]), f"plant {plants[k].as_dict()}, e0 = {starts[e]}, phase t0 = {phase:.6g} s"
    tol = EXIT_TOL if not sliding_tol else max(EXIT_TOL, sliding_tol * h)
    return SetOutcome(st.name, "proved", runs, worst, tol, worst < -tol, where)


def check_soundness(
    sc: Scenario, *, budget: int = 2000, n_plants: int = 4, n_starts: int = 4, n_phases: int = 2,
    duration: float = DEFAULT_DURATION, seed: int = 0,
) -> SoundnessResult:  # fmt: skip
    """Certify ``sc`` and try to contradict every verdict in the ODE (see the module docstring).

    Args:
        sc: the design (a case, its box, law, gains, reference).
        budget: the prover's box evaluations per face.
        n_plants: random interior plants besides the box's vertices.
        n_starts: random starts inside each set besides its corners and face points.
        n_phases: random phases of the reference besides t = 0.
        duration: horizon of each run, s.
        seed: seed of the plants, starts and phases.
    """
    from smc_mujoco.studies.replay import replay
    from smc_mujoco.theory.certify import certify
    from smc_mujoco.theory.regions import plants_of
    from smc_mujoco.theory.sampled import drift_rate

    t_start = time.perf_counter()
    rng = np.random.default_rng(seed)
    cert = certify(sc, budget=budget)
    floats = {s.name: s for s in sets_for(sc)}
    outcomes = []
    for sp in cert.sets:
        st = floats[sp.name]
        if sp.verdict == "proved":
            sliding = sp.exact.sliding or sp.exact.s_lo == sp.exact.s_hi
            m = drift_rate(sp.exact, cert.law, plants_of(sc.box), cert.ref) / st.s_half if sliding else 0.0
            outcomes.append(_proved_outcome(
                sc, st, cert.ref, rng, _Draws(n_plants, n_starts, n_phases, duration),
                extent=float(sp.exact.e1_reach()), sliding_tol=2.0 * m,
            ))  # fmt: skip
        elif sp.verdict == "falsified":
            ce = sp.counterexample
            if ce is None:  # an e1 face (Eq. 23) failed: plant-free, exact; there is no run to replay
                outcomes.append(SetOutcome(sp.name, "falsified", 0, math.nan, 0.0, False, "Eq. 23 fails exactly"))
                continue
            r = replay(sc, sp.name, ce, duration=duration, ref=cert.ref)
            if r["left"] is None:  # a profile's last instant: no run starts there, so nothing to confirm
                outcomes.append(SetOutcome(sp.name, "falsified", 0, math.nan, 0.0, False, str(r["why"])))
                continue
            margin = float(r["min_margin"])
            outcomes.append(SetOutcome(sp.name, "falsified", 1, margin, 0.0, not margin < 0, r["command"]))
        else:
            outcomes.append(SetOutcome(sp.name, sp.verdict, 0, math.nan, 0.0, False, sp.reason))
    return SoundnessResult(describe(sc), outcomes, time.perf_counter() - t_start)


def describe(sc: Scenario) -> str:
    """A design in one line: case, law, gains, the plant's scale, the reference."""
    ref = sc.reference
    if isinstance(ref, SineReference):
        r = f"sine {ref.amplitude:.3g} rad {ref.frequency:.3g} Hz"
    elif isinstance(ref, ProfileReference):
        r = f"profile of {ref.t.size} samples to {ref.end:.3g} s"
    elif ref.kind in ("move", "step"):
        r = f"{ref.kind} " + ", ".join(f"{k} {v:.3g}" if isinstance(v, float) else f"{k} {v}"
                                       for k, v in ref.params().items())  # fmt: skip
    else:
        r = "Eq. 29"
    g = "" if sc.law == "sgn" else f" gamma {sc.gamma:.4g}"
    return (f"case {sc.case} {sc.law} k {sc.k:.4g}{g} lambda {sc.lam:.3g} e_per {sc.e_per:.3g} J {sc.plant.J:.3g} "
            f"box ±{sc.box.rel:.0%} of {','.join(sc.box.varying)}; {r}")  # fmt: skip


# --------------------------------------------------------------------------- random designs


def profile_csv(path: Path, *, end: float, amplitude: float, f1: float, f2: float) -> ProfileReference:
    """A smooth recorded profile (two sines and a ramp, sampled at 100 Hz from t = 0 to ``end``), written as CSV."""
    from smc_mujoco.servo.references import read_profile

    t = np.arange(0.0, end + 1e-9, 0.01)
    x = amplitude * (np.sin(2 * np.pi * f1 * t) + 0.3 * np.sin(2 * np.pi * f2 * t + 1.0)) + 0.05 * amplitude * t
    rows = "".join(f"{float(a)!r},{float(b)!r}\n" for a, b in zip(t, x, strict=True))
    path.write_text("t,x_d\n" + rows, encoding="utf-8")
    return read_profile(path)


#: Where each parameter of a random design is drawn from (uniform on the interval; log10 where named so).
DESIGN_SPACE: dict[str, tuple[float, float]] = {
    "log10_scale": (-2.5, 0.0), "J": (0.5, 2.0), "Fs": (0.0, 2.0), "Fc": (0.1, 1.5), "vs": (0.005, 0.1),
    "sigma": (0.0, 2.0), "TL": (-1.5, 1.5), "rel": (0.0, 0.3), "amplitude": (0.01, 0.3),
    "log10_frequency": (-0.7, 0.7), "phase": (-math.pi, math.pi), "lam": (5.0, 60.0), "log10_e_per": (-4.0, -2.5),
    "e1": (-0.04, 0.04), "e2": (-0.5, 0.5), "k_factor": (0.3, 1.6), "gamma_factor": (0.5, 2.0),
    "f1": (0.2, 2.0), "f2": (0.2, 2.0),
}  # fmt: skip
#: The choices of a random design.
DESIGN_CHOICES: dict[str, tuple[str, ...]] = {
    "reference": ("paper", "sine", "file", "move"), "law": ("atan", "sat", "tanh", "sgn"), "case": ("A", "B", "C"),
}
#: Parameters that may vary in a random design's box (1 to 3 of them).
BOX_NAMES: tuple[str, ...] = ("J", "Fs", "Fc", "sigma", "TL")


def move_of(p: dict[str, object]) -> Reference:
    """A back-and-forth point-to-point move of a random design, as fast as its sine would be.

    ``amplitude`` is the distance, ``w = 2 pi 10^log10_frequency`` sets v_max = w amplitude and
    a_max = w^2 amplitude (the sine's bounds); a positive ``phase`` makes it an S-curve with jerk
    ``w^3 amplitude``, else a trapezoid; each end dwells 0.05 s, twice forward and back.

    Args:
        p: the drawn parameters (:data:`DESIGN_SPACE`).
    """
    from smc_mujoco.servo.moves import reference_from_params

    a, w = float(p["amplitude"]), 2 * math.pi * 10 ** float(p["log10_frequency"])
    params: dict[str, object] = {"distance": a, "v_max": w * a, "a_max": w * w * a, "dwell": 0.05, "repeat": 2,
                                 "back_and_forth": True}  # fmt: skip
    if float(p["phase"]) > 0:
        params.update(profile="s-curve", jerk=w**3 * a)
    return reference_from_params("move", params)


def design_from(p: dict[str, object], folder: Path) -> Scenario:
    """The design of the parameters ``p`` (the keys of :data:`DESIGN_SPACE` and :data:`DESIGN_CHOICES`, and
    ``names``, the box's varying parameters): Table 1's plant scaled, gains a factor of the case's bound.

    A smooth law gets case A, B or C as drawn (under case B its Theta is tried too); sgn gets case B. k is
    ``k_factor`` times the case's smallest admissible gain, so more than half of the draws are below it.

    Args:
        p: the drawn parameters.
        folder: where a profile reference's CSV is written.
    """
    from smc_mujoco.theory.design import design_case, gamma_for

    scale = 10 ** float(p["log10_scale"])  # the paper's servo is scale 1 (J = 0.2 kg m^2)
    plant = ServoParams(J=0.2 * scale * p["J"], Fs=2.19 * scale * p["Fs"], Fc=16.69 * scale * p["Fc"], vs=p["vs"],
                        sigma=0.65 * scale * p["sigma"], TL=2.0 * scale * p["TL"])  # fmt: skip
    box = UncertaintyBox(nominal=plant, rel=float(p["rel"]), names=tuple(p["names"]))
    if p["reference"] == "sine":
        ref: Reference = SineReference(float(p["amplitude"]), 10 ** float(p["log10_frequency"]),
                                       phase=float(p["phase"]))  # fmt: skip
    elif p["reference"] == "file":
        digest = hashlib.sha256(repr(sorted((k, str(v)) for k, v in p.items())).encode()).hexdigest()[:12]
        name = f"profile-{digest}.csv"
        ref = profile_csv(folder / name, end=2.0, amplitude=float(p["amplitude"]), f1=float(p["f1"]), f2=float(p["f2"]))
    elif p["reference"] == "move":
        ref = move_of(p)
    else:
        ref = PaperReference()
    law = str(p["law"])
    case = "B" if law == "sgn" else str(p["case"])
    lam, e_per = float(p["lam"]), 10 ** float(p["log10_e_per"])
    e0 = (float(p["e1"]), float(p["e2"]))
    vd, ad = ref.bounds()
    d = design_case(case, box=box, lam=lam, e_per=e_per, e0=e0, reference_bounds=(vd, ad))
    k = d.k_bound * float(p["k_factor"])
    gamma = 0.0 if law == "sgn" else gamma_for(1.25, lam * e_per) * float(p["gamma_factor"])
    return Scenario(f"sound-{case}-{law}", case, law, k, gamma, e0, plant=plant, lam=lam, duration=DEFAULT_DURATION,
                    box=box, reference=ref, e_per=e_per, design_e0=e0)  # fmt: skip


def random_design(rng: np.random.Generator, folder: Path) -> Scenario:
    """A design drawn from ``rng`` over :data:`DESIGN_SPACE` (see :func:`design_from`)."""
    p: dict[str, object] = {k: float(rng.uniform(lo, hi)) for k, (lo, hi) in DESIGN_SPACE.items()}
    p.update({k: str(rng.choice(v)) for k, v in DESIGN_CHOICES.items()})
    p["names"] = tuple(str(n) for n in rng.choice(BOX_NAMES, size=int(rng.integers(1, 4)), replace=False))
    return design_from(p, folder)
