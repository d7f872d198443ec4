"""Claim 3 explained: which reading of the paper would give the maxima that Figs. 2b and 3b print.

The ODE gives max|e1| = 2.374e-4 rad and max|e2| = 1.202e-2 rad/s for A-origin against the printed
1.5e-4 rad and 6.5e-3 rad/s. Each reading below is one stated hypothesis about what the paper did
differently (its equations as printed, the friction, the controller's constant, the numerics, what the
figure shows), run once in the ODE with everything else unchanged; nothing is tuned. For every reading
that brings both maxima under the printed values, the paper's other printed numbers are recomputed
under the same reading: Appendix A/B's F_max and h, Fig. 6's tracking within 0.12 s (B-1) and Fig. 9's
|u| <= 42 N m after 0.05 s (C-1).
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field

import numpy as np

from smc_mujoco.printed import FIG_E1_MAX, FIG_E2_MAX, PAPER_DESIGNS, TRACK_T, U_AFTER, U_BOUND
from smc_mujoco.servo.scenario import SCENARIOS, Scenario
from smc_mujoco.sim.timestep import SGN_DT, choose_dt
from smc_mujoco.studies import variants as V
from smc_mujoco.studies.ledger.tolerances import H_RTOL, TRACK_FRAC, TRACK_READ_TOL


@dataclass(frozen=True)
class Reading:
    """One hypothesis: the nominal model with one element changed.

    Attributes:
        key: short name; text: the hypothesis in words.
        friction, load, law, ref: the variant ids of :mod:`smc_mujoco.studies.variants`.
        plant: parameter overrides, SI units; k, lam: gain (N m) and slope (1/s) overrides (None: the scenario's).
        solver: "rk4" (the engine's step unless ``dt``) or "dopri45" (ode45's defaults: rtol 1e-3, atol 1e-6).
        dt: fixed step, s; hold: controller rate, Hz (zero-order hold).
        output: how the figure is read: "all", "tail" (t >= 1 s), "first" (t <= 0.1 s), "sampled" (every
            ``sample`` s), "diff" (e2 as the backward difference of e1 sampled every ``sample`` s) or
            "filtered" (e2 as de1/dt through a first-order filter of time constant ``sample`` s).
    """

    key: str
    text: str
    friction: int = V.FR_EQ27
    load: int = V.LD_CONST
    law: int | None = None
    ref: int = V.RF_OWN
    plant: dict[str, float] = field(default_factory=dict)
    k: float | None = None
    lam: float | None = None
    solver: str = "rk4"
    dt: float | None = None
    hold: float | None = None
    output: str = "all"
    sample: float = 0.0


_P = SCENARIOS["A-origin"].plant
READINGS: tuple[Reading, ...] = (
    Reading("as-built", "the model as the package reads the paper (the check against the ODE engine)"),
    Reading("ad-printed-error", "a_d with the printed minus sign, in the error equation (Eq. 28, 30)",
            ref=V.RF_PRINTED_ERR),
    Reading("ad-printed-ref", "a_d with the printed minus sign, and the reference integrated from it",
            ref=V.RF_PRINTED_REF),
    Reading("friction-negative", "friction with the opposite sign (J x'' = u + F - T_L)", friction=V.FR_NEG),
    Reading("friction-additive", "friction (Fc + Fs w) sgn v + sigma v (stiction on top of Coulomb)",
            friction=V.FR_ADD),
    Reading("friction-exp-abs", "Stribeck term exp(-abs(v/vs)) instead of exp(-(v/vs)^2)", friction=V.FR_ABS),
    Reading("fs-fc-swapped", "Fs and Fc swapped (Fs = 16.69, Fc = 2.19 N m)", plant={"Fs": _P.Fc, "Fc": _P.Fs}),
    Reading("vs-0.001", "Stribeck velocity 0.001 rad/s", plant={"vs": 0.001}),
    Reading("vs-0.1", "Stribeck velocity 0.1 rad/s", plant={"vs": 0.1}),
    Reading("load-negative", "T_L = -2 N m (aiding the motion)", plant={"TL": -_P.TL}),
    Reading("load-zero", "T_L = 0", plant={"TL": 0.0}),
    Reading("load-sgn-v", "T_L sgn(v) (a load that opposes the motion)", load=V.LD_SGN),
    Reading("atan-no-2/pi", "u = -k atan(gamma s) without Eq. 14's 2/pi (k = 42)", law=V.LW_ATAN_NO_2PI),
    Reading("tanh-same-slope", "u = -(84/pi) tanh(141 s): Eq. 31's constant and slope, tanh", law=V.LW_TANH_2PI),
    Reading("sat-same-slope", "u = -(84/pi) sat(141 s): Eq. 31's constant and slope, saturation", law=V.LW_SAT_2PI),
    Reading("k-57", "k = 57 (Eq. 35's gain) for Figs. 2-3", k=57.0),
    Reading("lambda-2pi25", "lambda = 2 pi 25 rad/s (25 read as a frequency in Hz)", lam=2 * math.pi * 25.0),
    Reading("ode45", "variable-step Dormand-Prince at ode45's defaults (RelTol 1e-3, AbsTol 1e-6)",
            solver="dopri45"),
    Reading("rk4-1e-3", "fixed-step RK4 at 1e-3 s", dt=1e-3),
    Reading("rk4-1e-4", "fixed-step RK4 at 1e-4 s", dt=1e-4),
    Reading("hold-1kHz", "controller held at 1 kHz (zero-order hold)", hold=1e3),
    Reading("hold-5kHz", "controller held at 5 kHz", hold=5e3),
    Reading("hold-10kHz", "controller held at 10 kHz", hold=1e4),
    Reading("tail", "the figure's maximum over t >= 1 s (the orbit, not the transient)", output="tail"),
    Reading("first-0.1s", "the maximum over the first 0.1 s", output="first"),
    Reading("sampled-1ms", "output sampled every 1 ms", output="sampled", sample=1e-3),
    Reading("sampled-10ms", "output sampled every 10 ms", output="sampled", sample=1e-2),
    Reading("e2-difference", "e2 as the backward difference of e1 sampled every 1 ms", output="diff", sample=1e-3),
    Reading("e2-filtered", "e2 as de1/dt through a first-order filter, time constant 1 ms", output="filtered",
            sample=1e-3),
)  # fmt: skip


@dataclass(frozen=True)
class Run:
    """One simulated closed loop under a reading: every step's e1 (rad), e2 (rad/s), u (N m) at t (s)."""

    t: np.ndarray
    e1: np.ndarray
    e2: np.ndarray
    u: np.ndarray
    ok: bool


_LAW_IDS = {"sgn": V.LW_SGN, "atan": V.LW_ATAN}


def simulate(r: Reading, sc: Scenario) -> Run:
    """Run ``sc`` under reading ``r`` (its model variant and numerics; the output reading is separate)."""
    plant = sc.plant.replace(**r.plant)
    k = r.k if r.k is not None and sc.case == "A" else sc.k  # a gain read for Figs. 2-3 leaves B and C alone
    lam = r.lam if r.lam is not None else sc.lam
    law = r.law if r.law is not None else _LAW_IDS[sc.law]
    p = np.array([plant.J, plant.Fs, plant.Fc, plant.vs, plant.sigma, plant.TL, k, sc.gamma, lam])
    if sc.law == "sgn" and r.law is not None:  # a reading of the atan law leaves the sgn law of case B alone
        law = V.LW_SGN
    base = sc.replace(k=k, lam=lam, sample_rate=r.hold)
    if r.dt is not None:
        h, n = r.dt, math.ceil(sc.duration / r.dt - 1e-9)
    else:
        h, n = choose_dt([base]) if sc.law != "sgn" else (SGN_DT, round(sc.duration / SGN_DT))
    hold = 0 if r.hold is None else round((1.0 / r.hold) / h)
    flags = np.array([r.friction, r.load, law, r.ref, hold], dtype=np.int64)
    y0 = np.array(sc.e0, dtype=np.float64)
    if r.solver == "dopri45":
        out = V.dopri45(flags, p, y0, sc.duration, 1e-3, 1e-6, 4_000_000)
    else:
        out = V.rk4(flags, p, y0, h, n)
    return Run(*out)


def _read(run: Run, r: Reading) -> tuple[float, float]:
    """max|e1|, max|e2| as the figure shows them under the reading's output rule."""
    t, e1, e2 = run.t, run.e1, run.e2
    if r.output == "tail":
        m = t >= 1.0 - 1e-12
        return float(np.abs(e1[m]).max()), float(np.abs(e2[m]).max())
    if r.output == "first":
        m = t <= 0.1 + 1e-12
        return float(np.abs(e1[m]).max()), float(np.abs(e2[m]).max())
    if r.output in ("sampled", "diff"):
        ts = np.arange(0.0, t[-1] + 1e-12, r.sample)
        s1 = np.interp(ts, t, e1)
        if r.output == "sampled":
            return float(np.abs(s1).max()), float(np.abs(np.interp(ts, t, e2)).max())
        return float(np.abs(s1).max()), float(np.abs(np.diff(s1) / r.sample).max())
    if r.output == "filtered":
        # y' = (e2 - y) / tau, exact for e2 piecewise constant over each step (e2 = de1/dt of the run)
        a = np.exp(-np.diff(t) / r.sample)
        y = np.empty_like(e2)
        y[0] = 0.0
        for j in range(1, y.size):
            y[j] = a[j - 1] * y[j - 1] + (1 - a[j - 1]) * e2[j]
        return float(np.abs(e1).max()), float(np.abs(y).max())
    return float(np.abs(e1).max()), float(np.abs(e2).max())


def _design(r: Reading) -> dict[str, object]:
    """App. A / B's F_max and h recomputed with the reading's friction, load and lambda; against the printed."""
    box_hi = {n: getattr(_P, n) * 1.2 for n in ("J", "Fs", "Fc", "sigma", "TL")}
    plant = {**{n: getattr(_P, n) for n in ("Fs", "Fc", "vs", "sigma", "TL")}, **r.plant}
    hi = {n: (abs(plant[n]) * 1.2 if n in box_hi else plant[n]) for n in plant}
    lam = r.lam if r.lam is not None else 25.0
    out: dict[str, object] = {}
    for case, e2_max in (("A", 2 * lam * math.pi / 3600), ("B", 1.75)):
        v = np.linspace(0.0, e2_max + 1.0, 20001)
        F = np.array([V._friction(r.friction, x, hi["Fs"], hi["Fc"], hi["vs"], hi["sigma"]) for x in v])
        F_max = float(np.abs(F).max())
        h = F_max + hi["TL"] + box_hi["J"] * (12 * math.pi + lam * e2_max)
        pr = PAPER_DESIGNS[case]
        out[case] = {"F_max": F_max, "h": h, "printed_h": pr["h"], "printed_F_max": pr["F_max"],
                     "survives": abs(h - pr["h"]) / pr["h"] <= H_RTOL}  # fmt: skip
    return out


def _tracking_time(run: Run, sc: Scenario) -> float:
    """Fig. 6: the first time after which |e1| and |e2| stay within 5 % of |e1(0)| and |s(0)|, s."""
    tol1, tol2 = TRACK_FRAC * abs(sc.e0[0]), TRACK_FRAC * abs(sc.e0[1] + sc.lam * sc.e0[0])
    out_ = (np.abs(run.e1) > tol1) | (np.abs(run.e2) > tol2)
    if out_[-1]:
        return math.inf
    last = np.flatnonzero(out_)
    return float(run.t[last[-1] + 1]) if last.size else 0.0


def _others(r: Reading) -> dict[str, object]:
    """The paper's other printed numbers under the reading."""
    b1 = simulate(r, SCENARIOS["B-1"])
    c1 = simulate(r, SCENARIOS["C-1"])
    t_track = _tracking_time(b1, SCENARIOS["B-1"]) if b1.ok else math.inf
    u_after = float(np.abs(c1.u[c1.t >= U_AFTER - 1e-12]).max()) if c1.ok else math.inf
    design = _design(r)
    return {
        "design": design, "design_survives": all(d["survives"] for d in design.values()),
        "fig6_tracking_s": t_track, "fig6_survives": t_track <= TRACK_T * (1 + TRACK_READ_TOL),
        "fig9_max_abs_u": u_after, "fig9_survives": u_after <= U_BOUND,
    }  # fmt: skip


@dataclass(frozen=True)
class ReadingRow:
    """One reading's result: max|e1| (rad), max|e2| (rad/s), whether each is under the printed value."""

    key: str
    text: str
    max_abs_e1: float
    max_abs_e2: float
    e1_under: bool
    e2_under: bool
    ok: bool
    others: dict[str, object] | None = None


@dataclass(frozen=True)
class ReadingsStudy:
    """The table, the check of the unchanged reading against the ODE engine, and the verdict sentence."""

    rows: tuple[ReadingRow, ...]
    engine_max_abs_e1: float
    engine_max_abs_e2: float
    verdict: str
    seconds: float

    def as_dict(self) -> dict[str, object]:
        """Plain dict for report.json."""
        return asdict(self)

    def markdown(self) -> str:
        """The table for report.md, then the verdict."""
        lines = [
            f"| reading | max abs e1 (rad; printed {FIG_E1_MAX:g}) | max abs e2 (rad/s; printed {FIG_E2_MAX:g}) "
            "| both under | other printed numbers |",
            "|---|---|---|---|---|",
        ]
        for w in self.rows:
            if not w.ok:
                lines.append(f"| {w.text} | diverges | diverges | no | |")
                continue
            other = ""
            if w.others is not None:
                o = w.others
                other = (f"App. A/B {'kept' if o['design_survives'] else 'broken'}; Fig. 6 "
                         f"{o['fig6_tracking_s']:.3g} s {'kept' if o['fig6_survives'] else 'broken'}; Fig. 9 "
                         f"{o['fig9_max_abs_u']:.3g} N m {'kept' if o['fig9_survives'] else 'broken'}")  # fmt: skip
            both = "yes" if w.e1_under and w.e2_under else "no"
            lines.append(f"| {w.text} | {w.max_abs_e1:.4g} | {w.max_abs_e2:.4g} | {both} | {other} |")
        return "\n".join(lines) + f"\n\n{self.verdict}\n"


def _verdict(rows: tuple[ReadingRow, ...]) -> str:
    hits = [w for w in rows if w.ok and w.e1_under and w.e2_under]
    if not hits:
        return "Claim 3: not reproduced as printed; no reading tried reproduces it."
    parts = []
    for w in hits:
        o = w.others or {}
        kept = [n for n, key in (("App. A/B", "design_survives"), ("Fig. 6", "fig6_survives"),
                                  ("Fig. 9", "fig9_survives")) if o.get(key)]  # fmt: skip
        broken = [n for n, key in (("App. A/B", "design_survives"), ("Fig. 6", "fig6_survives"),
                                    ("Fig. 9", "fig9_survives")) if not o.get(key)]  # fmt: skip
        keeps = f"keeps {', '.join(kept)}" if kept else ""
        breaks = f"breaks {', '.join(broken)}" if broken else ""
        parts.append(f"reading '{w.key}' ({w.text}), which {' and '.join(x for x in (keeps, breaks) if x)}")
    return "Claim 3: not reproduced as printed; reproduced by " + "; by ".join(parts) + "."


def run_readings(*, readings: tuple[Reading, ...] = READINGS) -> ReadingsStudy:
    """Run every reading once on A-origin (and, where it reproduces the figure, on B-1 and C-1)."""
    from smc_mujoco.sim import engines

    t0 = time.perf_counter()
    sc = SCENARIOS["A-origin"]
    tr = engines.simulate(sc, engine="ode", warn=False)
    eng_e1, eng_e2 = float(tr.stats["max_abs_e1"][0]), float(tr.stats["max_abs_e2"][0])
    rows = []
    model = {f: getattr(READINGS[0], f) for f in ("friction", "load", "law", "ref", "plant", "k", "lam", "solver",
                                                 "dt", "hold")}  # fmt: skip
    as_built = simulate(READINGS[0], sc)
    for r in readings:
        same_model = all(getattr(r, f) == v for f, v in model.items())
        run = as_built if same_model else simulate(r, sc)  # an output reading reads the as-built run
        if not run.ok:
            rows.append(ReadingRow(r.key, r.text, math.inf, math.inf, False, False, False))
            continue
        e1, e2 = _read(run, r)
        under = (e1 <= FIG_E1_MAX, e2 <= FIG_E2_MAX)
        others = _others(r) if all(under) else None
        rows.append(ReadingRow(r.key, r.text, e1, e2, under[0], under[1], True, others))
    rows_t = tuple(rows)
    return ReadingsStudy(rows_t, eng_e1, eng_e2, _verdict(rows_t), time.perf_counter() - t0)
