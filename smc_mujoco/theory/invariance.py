"""An analytic check of the invariance proofs, independent of any simulation.

The paper proves each set invariant with Lyapunov conditions on its boundary:

* ``V = |s|`` (Eq. 4): ``V' = s' sgn(s) < 0`` on a face ``|s| = c`` (Eq. 5 for sgn, Eq. 16 for atan),
  with ``s' = (u - F - T_L) / J - a_d + lam e2`` (Eq. 30) and the friction F of Eq. 27 at the
  velocity the point implies, ``x' = e2 + v_d``;
* the sliding condition on Theta's closed face ``s = 0`` (Eq. 5-9): s' points towards s = 0 from both
  sides, so the state reaches it and stays on it;
* ``V = e1^2 / 2`` (Eq. 21-23): ``V' = e1 e2 <= 0`` where ``|e1| > delta / lam``, on the e1 faces of the
  bounded sets and, for Gamma, over the strip beyond ``|e1| = delta / lam``.

:func:`check_invariance` evaluates them on a dense sampling of every face of the scenario's sets
(:func:`smc_mujoco.theory.sets.sets_for`), for every vertex of the uncertainty box plus the nominal plant
and for phases of the reference over one period, and reports the worst margin and where it occurs.
The control law, friction and reference are the package's own (no second implementation).
Friction is sampled as Eq. 27 gives it (F = 0 exactly at v = 0, sgn(0) = 0); points next to
v = 0 see its one-sided limits +-Fs, which for Table 1 (Fs < Fc) are never the worst case.

Margins: on an s face the *torque surplus* ``-J V'`` in N m (``k phi(gamma |s|) - sgn(s) (f + lam e2) / g``
in the paper's terms, Eq. 5 / 16), comparable with h; on an e1 face ``-V'`` in rad^2/s. A condition
holds when its margin is > 0 (strict ones) or >= 0 up to rounding (Eq. 23's non-strict one).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from smc_mujoco.errors import UsageError
from smc_mujoco.servo.control import LAWS, smc_control
from smc_mujoco.servo.friction import stribeck
from smc_mujoco.servo.params import ServoParams, UncertaintyBox
from smc_mujoco.servo.references import Reference
from smc_mujoco.servo.scenario import Scenario
from smc_mujoco.theory.design import atan_gain_bound, case_design
from smc_mujoco.theory.enclosures import enclosure_of
from smc_mujoco.theory.sets import ErrorSet, sets_for

#: Relative rounding allowance of the non-strict condition of Eq. 23 (zero at the sets' corners).
ROUND_TOL = 1e-12


@dataclass(frozen=True)
class FaceCheck:
    """One Lyapunov condition on one face (or region) of one set, over all points, plants and phases.

    Attributes:
        set_name: "Theta", "Gamma", "Delta" or "Omega".
        face: e.g. ``"s = +0.0218"``, ``"e1 = -0.000873"``, ``"s = 0 (sliding)"``, ``"strip |e1| > delta/lam"``.
        condition: the paper's condition, with its equation number.
        strict: whether the condition is ``< 0`` (True) or ``<= 0`` (False).
        units: units of ``worst_margin``.
        worst_margin: the smallest margin found (> 0, or >= 0 when not strict: it holds).
        rel_margin: ``worst_margin`` over its scale (the gain k for torques, ``lam e1_max^2`` for e1 faces).
        holds: whether the condition held at every sampled point.
        e1, e2: the worst point, rad and rad/s.
        t: the reference phase of the worst case, s in [0, 1).
        plant: the worst plant's parameters; ``vertex``: its index in ``UncertaintyBox.vertices()`` (-1: nominal).
        n_evaluated: points x plants x phases evaluated.
        needed_k: for s faces of a law ``-k phi(gamma s)`` without saturation, the smallest gain that makes
            this face hold, N m (NaN elsewhere).
    """

    set_name: str
    face: str
    condition: str
    strict: bool
    units: str
    worst_margin: float
    rel_margin: float
    holds: bool
    e1: float
    e2: float
    t: float
    vertex: int
    plant: dict[str, float]
    n_evaluated: int
    needed_k: float


@dataclass(frozen=True)
class InvarianceReport:
    """All conditions for one scenario's controller and sets.

    Attributes:
        scenario: scenario name; law, k, gamma, lam: its controller.
        checks: one :class:`FaceCheck` per face and condition.
        holds: every condition held.
        worst: the s-face check (the one that depends on plant, gain and phase) with the smallest
            ``rel_margin``; the e1 faces (Eq. 23) are plant-free and have zero margin at the corners
            ``s = lam e1_max`` by construction.
        k_critical: smallest gain for which every s-face condition holds (max of ``needed_k``), N m.
        k_bound: the paper's sufficient gain (Eq. 16 ``pi h / (2 atan(gamma delta))`` for atan, Eq. 6 ``h``
            for sgn) at the scenario's design, N m; the design bound is conservative, so
            ``k_critical <= k_bound`` is expected.
        n_plants, n_phase, n_points: sampling used.
    """

    scenario: str
    law: str
    k: float
    gamma: float
    lam: float
    checks: tuple[FaceCheck, ...]
    holds: bool
    worst: FaceCheck
    k_critical: float
    k_bound: float
    n_plants: int
    n_phase: int
    n_points: int

    def as_dict(self) -> dict[str, object]:
        """Plain dict for JSON."""
        return asdict(self)

    @property
    def k_critical_why(self) -> str:
        """Why ``k_critical`` is not a number ("" when it is one)."""
        if math.isfinite(self.k_critical):
            return ""
        s_faces = [c for c in self.checks if c.units == "N m"]
        if not s_faces:
            return "no s-face to check, so no gain to find"
        if all(math.isnan(c.needed_k) for c in s_faces):
            return "the actuator limit caps the torque, so the face conditions do not scale with k"
        return "the law gives no torque on an s-face, so no gain meets it"

    def k_critical_text(self) -> str:
        """``k_critical`` for people: the gain in N m, or ``none`` with :attr:`k_critical_why`."""
        return f"{self.k_critical:.4g} N m" if math.isfinite(self.k_critical) else f"none ({self.k_critical_why})"


def _plants(box: UncertaintyBox) -> list[tuple[int, ServoParams]]:
    return [(-1, box.nominal), *enumerate(box.vertices())]


def _s_dot(
    e1: NDArray[np.float64],
    e2: NDArray[np.float64],
    u: NDArray[np.float64],
    p: ServoParams,
    t: NDArray[np.float64],
    lam: float,
    ref: Reference,
) -> NDArray[np.float64]:
    """s' of Eq. 30 at points (P, 1) and phases (1, T): ``(u - F - T_L) / J - a_d + lam e2``, (P, T)."""
    _, vd, ad = ref.evaluate(t)
    v = e2 + vd  # the velocity the point implies
    F = stribeck(v, p.Fs, p.Fc, p.vs, p.sigma)
    return (u - F - p.TL) / p.J - ad + lam * e2


class _Grid(NamedTuple):
    """Where the face conditions are sampled: the design, its plants ``(vertex or -1, params)``, the reference
    phases t (T,), s, and the points per face."""

    sc: Scenario
    plants: list[tuple[int, ServoParams]]
    t: NDArray[np.float64]
    n_points: int


def _s_face_check(
    st: ErrorSet, c: float, sigma: float, grid: _Grid, *, u_side: float | None = None, face: str, condition: str
) -> FaceCheck:
    """``sigma s' < 0`` on the face s = c (points along e1), torque margin ``-J sigma s'``."""
    sc, plants, t, n_points = grid
    a = st.e1_limit()
    e1 = np.linspace(-a, a, n_points)[:, None]
    e2 = c - st.lam * e1
    # the control on the face; on s = 0 the one-sided limit from the side ``u_side`` (sgn(0) = 0 otherwise)
    s_eval = np.full_like(e1, c) if u_side is None else np.full_like(e1, u_side * 1e-300)
    u = smc_control(s_eval, sc.law_id, sc.k, sc.gamma, sc.u_max)
    phi = abs(
        float(smc_control(np.array([abs(c) if u_side is None else 1e-300]), sc.law_id, 1.0, sc.gamma, math.inf)[0])
    )
    worst = (math.inf, 0, 0, -2)
    need = -math.inf
    for vi, p in plants:
        m = -p.J * sigma * _s_dot(e1, e2, u, p, t[None, :], st.lam, sc.reference)  # torque surplus, N m
        j = int(np.argmin(m))
        if m.flat[j] < worst[0]:
            worst = (float(m.flat[j]), j // t.size, j % t.size, vi)
        # surplus = k phi - disturbance, so the disturbance the gain must beat is k phi - surplus
        need = max(need, float((sc.k * phi - m).max()) / phi if phi > 0 else math.inf)
    mval, pi, ti, vi = worst
    plant = dict(plants[vi + 1][1].as_dict()) if vi >= -1 else {}
    saturating = math.isfinite(sc.u_max)
    return FaceCheck(
        set_name=st.name, face=face, condition=condition, strict=True, units="N m", worst_margin=mval,
        rel_margin=mval / sc.k, holds=bool(mval > 0), e1=float(e1[pi, 0]), e2=float(e2[pi, 0]), t=float(t[ti]),
        vertex=vi, plant=plant, n_evaluated=n_points * t.size * len(plants),
        needed_k=math.nan if saturating else need,
    )  # fmt: skip


def _kinematic_check(st: ErrorSet, e1: NDArray[np.float64], s: NDArray[np.float64], *, face: str) -> FaceCheck:
    """Eq. 23: ``V' = e1 e2 = e1 (s - lam e1) <= 0`` at the given points (no plant dependence)."""
    e2 = s - st.lam * e1
    m = -(e1 * e2) + 0.0  # -V', rad^2/s (+ 0.0: no "-0" at the corners)
    j = int(np.argmin(m))
    a = st.e1_max if st.bounded else float(np.abs(e1).max())
    scale = st.lam * a * a
    return FaceCheck(
        set_name=st.name, face=face, condition="Eq. 21-23: d(e1^2/2)/dt = e1 e2 <= 0 where |e1| > delta/lam",
        strict=False, units="rad^2/s", worst_margin=float(m.flat[j]), rel_margin=float(m.flat[j]) / scale,
        holds=bool(m.flat[j] >= -ROUND_TOL * scale), e1=float(e1.flat[j]), e2=float(e2.flat[j]), t=math.nan,
        vertex=-1, plant={}, n_evaluated=int(m.size), needed_k=math.nan,
    )  # fmt: skip


def _s_face_checks(st: ErrorSet, grid: _Grid) -> list[FaceCheck]:
    """The set's faces s = const: the outer faces, and Theta's closed face s = 0."""
    scenario = grid.sc
    checks: list[FaceCheck] = []
    eq_s = "Eq. 5" if scenario.law == "sgn" else "Eq. 16"
    faces: list[tuple[float, float]] = []
    if st.s_hi > 0:
        faces.append((st.s_hi, 1.0))
    if st.s_lo < 0:
        faces.append((st.s_lo, -1.0))
    for c, sig in faces:
        checks.append(_s_face_check(st, c, sig, grid, face=f"s = {c:+.6g}",
                                    condition=f"{eq_s}: d|s|/dt = s' sgn(s) < 0 (V = |s|, Eq. 4)"))  # fmt: skip
    if st.name == "Theta" and scenario.law != "sgn":
        # a smooth law gives u = 0 on the closed face s = 0: s' must point into Theta there
        inner = [1.0, -1.0] if st.s_hi == st.s_lo else [1.0 if st.s_hi > 0 else -1.0]
        for side in inner:
            checks.append(_s_face_check(
                st, 0.0, -side, grid, face="s = 0 (not left through)",
                condition="the closed face s = 0: s' points into the set (u = 0 there under a smooth law)",
            ))  # fmt: skip
    if st.name == "Theta" and scenario.law == "sgn":
        # the closed face s = 0: the state must reach it (from Theta's side) and not cross it (from the other)
        inner = 1.0 if st.s_hi > 0 or st.s_hi == st.s_lo else -1.0
        for side, what in ((inner, "reached from inside"), (-inner, "not crossed from outside")):
            checks.append(_s_face_check(
                st, 0.0, side, grid, u_side=side, face=f"s = 0 ({what})",
                condition="Eq. 5-9: sliding condition s s' < 0 on both sides of s = 0",
            ))  # fmt: skip
    return checks


def _e1_face_checks(st: ErrorSet, n_points: int) -> list[FaceCheck]:
    """Eq. 23 on the set's faces |e1| = e1_max (a bounded set), or on its strip beyond delta/lam (an unbounded one)."""
    checks: list[FaceCheck] = []
    if st.bounded:
        s = np.linspace(st.s_lo, st.s_hi, n_points)
        for sign in (1.0, -1.0):
            e1 = np.full_like(s, sign * st.e1_max)
            checks.append(_kinematic_check(st, e1, s, face=f"e1 = {sign * st.e1_max:+.6g}"))
    else:
        a = st.e1_limit()
        inner = (st.s_hi - st.s_lo) / (2.0 * st.lam)  # delta / lam
        if a > inner:
            e1g, sg = np.meshgrid(np.linspace(inner, a, n_points)[1:], np.linspace(st.s_lo, st.s_hi, n_points))
            e1g = np.concatenate([e1g.ravel(), -e1g.ravel()])
            sg = np.concatenate([sg.ravel(), sg.ravel()])
            checks.append(_kinematic_check(st, e1g, sg, face=f"strip delta/lam < |e1| <= {a:.6g}"))
    return checks


def check_invariance(
    scenario: Scenario,
    *,
    box: UncertaintyBox | None = None,
    n_points: int = 101,
    n_phase: int = 1000,
) -> InvarianceReport:
    """Check the Lyapunov conditions of the scenario's sets on their boundaries.

    Args:
        scenario: controller (law, k, gamma, lam, u_max) and case (which sets apply).
        box: plants to check: its 32 vertices and its nominal (default: the scenario's box).
        n_points: points per face (the ends, i.e. the corners, included).
        n_phase: reference phases t in [0, 1) (the reference has period 1 s).

    Returns:
        the report; ``holds`` is False as soon as one condition fails at one sampled point.
    """
    if n_points < 2 or n_phase < 1:
        raise UsageError(f"n_points={n_points!r} must be >= 2 and n_phase={n_phase!r} >= 1")
    sets = sets_for(scenario)
    if not sets:
        raise UsageError(f"scenario {scenario.name!r} has no design case, so no invariant sets to check")
    box = box if box is not None else scenario.box
    plants = _plants(box)
    enc = enclosure_of(scenario.reference)
    t0, t1 = enc.domain
    t = t0 + np.arange(n_phase) * ((t1 - t0) / n_phase) if enc.periodic else np.linspace(t0, t1, n_phase)
    grid = _Grid(scenario, plants, t, n_points)
    checks = [c for st in sets for c in _s_face_checks(st, grid) + _e1_face_checks(st, n_points)]
    needed = [c.needed_k for c in checks if math.isfinite(c.needed_k)]
    dynamic = [c for c in checks if c.units == "N m"]
    worst = min(dynamic or checks, key=lambda c: c.rel_margin)
    return InvarianceReport(
        scenario=scenario.name, law=scenario.law, k=scenario.k, gamma=scenario.gamma, lam=scenario.lam,
        checks=tuple(checks), holds=all(c.holds for c in checks), worst=worst,
        k_critical=max(needed) if needed else math.nan, k_bound=paper_bound(scenario, box),
        n_plants=len(plants), n_phase=n_phase, n_points=n_points,
    )  # fmt: skip


def paper_bound(sc: Scenario, box: UncertaintyBox) -> float:
    """The design's sufficient gain for the scenario's case: Eq. 6 (sgn) or Eq. 16 (atan) at the design's h."""
    if sc.case not in ("A", "B", "C"):
        return math.nan
    d = case_design(sc.case, box, sc.lam, sc.design_e0, *sc.reference_bounds, sc.e_per)
    if sc.law == "sgn":
        return d.h
    if sc.law_id == LAWS["atan"] and math.isfinite(d.delta):
        return atan_gain_bound(d.h, sc.gamma, d.delta)
    return math.nan


def format_report(rep: InvarianceReport) -> str:
    """A short table of the checks for people."""
    lines = [
        f"{rep.scenario}: {rep.law}, k = {rep.k:g} N m, gamma = {rep.gamma:g}, lambda = {rep.lam:g}; "
        f"{rep.n_plants} plants x {rep.n_phase} phases x {rep.n_points} points per face",
        f"{'set':6} {'face':34} {'worst margin':>14} {'units':8} {'holds':5}  where (e1, e2, t, vertex)",
    ]
    for c in rep.checks:
        lines.append(
            f"{c.set_name:6} {c.face:34} {c.worst_margin:>14.5g} {c.units:8} {'yes' if c.holds else 'NO':5}  "
            f"({c.e1:.4g}, {c.e2:.4g}, {c.t:.4g}, {c.vertex})"
        )
    bound = f"the design's sufficient bound {rep.k_bound:.4g}"
    lines.append(f"k_critical = {rep.k_critical_text()} ({bound}); all hold: {rep.holds}")
    return "\n".join(lines)
