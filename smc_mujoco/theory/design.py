"""Gain design from the invariant sets (Eq. 6, 10-12, 16-20, 24; Appendices A and B).

The theory is stated for the second-order affine system of Eq. 2,
``x1' = x2, x2' = f(x) + g(x) u`` with ``g > 0``. Everything the gain needs from the plant is
one number, ``h = max |(f(x) + lambda x2) / g(x)|`` over the region the state stays in (Eq. 6).
The generic functions below take ``h``; :func:`servo_h` computes it for the servo of Eq. 26-28
over an uncertainty box, and :func:`design_case` runs the paper's three designs.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from functools import lru_cache

import numpy as np

from smc_mujoco.errors import UsageError, require_choice, require_finite, require_positive
from smc_mujoco.printed import PAPER_DESIGNS
from smc_mujoco.servo.control import smc_control
from smc_mujoco.servo.friction import stribeck
from smc_mujoco.servo.params import UncertaintyBox
from smc_mujoco.servo.reference import AD_MAX, VD_MAX

#: Default safety margin alpha of Eq. 18-19: the gain is ``alpha * bound`` rounded up to
#: :data:`GAIN_DIGITS` significant digits. The paper states only alpha > 1; 1 % above the bound is the rule
#: used here (it gives the paper's 42, 45 and 57 N m).
DEFAULT_ALPHA = 1.01
#: Significant digits a designed gain is rounded up to: relative to the bound, so a servo whose bound is
#: 0.2366 N m gets 0.24 N m (not 1 N m), and the gain is at most 10 % above alpha times the bound.
GAIN_DIGITS = 2

#: The paper's permissible steady-state error |e1| < e_per of Appendix A, rad (pi/3600).
PAPER_E_PER: float = PAPER_DESIGNS["A"]["e_per"]

#: The paper's rounded slope gamma of the atan law (Appendix A; Eq. 20 gives 141.07), s/rad: the
#: scenarios' value, and the one a smooth law takes when it replaces the sgn law of case B.
PAPER_GAMMA: float = PAPER_DESIGNS["A"]["gamma"]


def boundary_layer(lam: float, e_per: float = PAPER_E_PER) -> float:
    """The boundary layer of Δδ, ``delta = lambda e_per`` (Eq. 24), rad/s.

    Args:
        lam: slope lambda of s = e2 + lambda e1, 1/s.
        e_per: permissible |e1|, rad (default the paper's pi/3600).
    """
    return lam * e_per  # Eq. 24


def friction_bound(box: UncertaintyBox, v_max: float) -> float:
    """``max |F(v)|`` of Eq. 27 over ``|v| <= v_max`` and every plant in ``box``, N m.

    Each term of Eq. 27 grows with Fs, Fc and sigma, so the upper edges of the box bound F;
    the maximum over v is taken on a dense grid (with both ends), since F need not be monotone
    in v when Fs > Fc.
    """
    v = np.concatenate([np.linspace(0.0, v_max, 20001), [v_max]])
    F = stribeck(v, box.upper("Fs"), box.upper("Fc"), box.lower("vs"), box.upper("sigma"))
    F2 = stribeck(v, box.upper("Fs"), box.upper("Fc"), box.upper("vs"), box.upper("sigma"))
    return float(max(np.abs(F).max(), np.abs(F2).max()))


@dataclass(frozen=True)
class HBound:
    """The terms of h (Eq. A-1) for the servo: ``h = F_max + TL_max + J_max (ad_max + lambda e2_max)``.

    Attributes:
        h: the bound of Eq. 6, N m.
        F_max: friction bound at ``v_max``, N m.
        TL_max: largest |T_L| in the box, N m.
        J_max: largest J in the box, kg m^2.
        e2_max: bound on |e2| in the set the state stays in, rad/s.
        v_max: ``e2_max + max |v_d|``, rad/s.
    """

    h: float
    F_max: float
    TL_max: float
    J_max: float
    e2_max: float
    v_max: float


def servo_h(
    box: UncertaintyBox, *, lam: float, e2_max: float, vd_max: float = VD_MAX, ad_max: float = AD_MAX
) -> HBound:
    """h of Eq. 6 for the servo (Eq. 28) over the box: Eq. A-1.

    With ``f = (-F - T_L)/J - a_d`` and ``g = 1/J``, ``(f + lambda e2)/g = -F - T_L - J a_d + lambda J e2``.
    """
    lam = require_positive("lambda", lam)
    v_max = e2_max + vd_max
    F_max = friction_bound(box, v_max)
    TL_max = box.abs_max("TL")
    J_max = box.upper("J")
    h = F_max + TL_max + J_max * ad_max + lam * J_max * e2_max
    return HBound(h=h, F_max=F_max, TL_max=TL_max, J_max=J_max, e2_max=e2_max, v_max=v_max)


def gamma_for(beta: float, delta: float) -> float:
    """gamma of Eq. 20: ``gamma delta = tan(pi / (2 beta))``, s/rad. Needs beta > 1."""
    if not beta > 1.0 or not math.isfinite(beta):
        raise UsageError(f"beta={beta!r} must be > 1 (Eq. 19-20)")
    delta = require_positive("delta", delta)
    return math.tan(math.pi / (2.0 * beta)) / delta


def atan_gain_bound(h: float, gamma: float, delta: float) -> float:
    """Smallest k that makes Gamma = {|s| < delta} attractive under the atan law (Eq. 16), N m."""
    return math.pi * h / (2.0 * math.atan(gamma * delta))


def round_gain(bound: float, alpha: float) -> float:
    """The gain actually used: ``alpha * bound`` rounded up to :data:`GAIN_DIGITS` significant digits, N m.

    Rounding is relative to the gain's size (41.1 -> 42, 56.25 -> 57, 0.239 -> 0.24, 275 -> 280), never to a
    whole N m; the result is the decimal number it prints as.

    Args:
        bound: the smallest admissible gain, N m (> 0).
        alpha: the margin of Eq. 18 (>= 1).
    """
    if not alpha >= 1.0 or not math.isfinite(alpha):
        raise UsageError(f"alpha={alpha!r} must be >= 1 (Eq. 18)")
    x = alpha * bound
    if not math.isfinite(x):
        raise UsageError(f"the gain bound {bound!r} N m is not finite: the plant parameters are too large for a design")
    if not x > 0:
        raise UsageError(f"the gain bound {bound!r} N m must be > 0 for a design")
    exp = math.floor(math.log10(x)) - (GAIN_DIGITS - 1)
    digits = math.ceil(x / 10.0**exp - 1e-9)  # 1e-9: a bound that is a round number up to rounding stays it
    return float(f"{digits}e{exp}")


@dataclass(frozen=True)
class ThetaBounds:
    """Bounds of the first invariant set Theta (Eq. 9-12) from an initial error.

    Attributes:
        s0: s(0), rad/s.
        e1_max: ``max(|e1(0)|, |s0| / lambda)`` (Eq. 10), rad.
        e2_max_eq12: ``max(|e2(0)|, |s0|)`` as Eq. 12 prints it, rad/s.
        e2_max: ``|s0| + lambda e1_max``, the largest |e2| = |s - lambda e1| in Theta, rad/s
            (what Appendix B uses: 1.75 for e(0) = (0.035, 0)).
    """

    s0: float
    e1_max: float
    e2_max_eq12: float
    e2_max: float


def theta_bounds(e0: tuple[float, float], lam: float) -> ThetaBounds:
    """Bounds of Theta (Eq. 11) for the initial error ``e0 = (e1(0), e2(0))``."""
    e1, e2 = (require_finite("e0[0]", e0[0]), require_finite("e0[1]", e0[1]))
    lam = require_positive("lambda", lam)
    s0 = e2 + lam * e1
    e1_max = max(abs(e1), abs(s0) / lam)
    return ThetaBounds(s0=s0, e1_max=e1_max, e2_max_eq12=max(abs(e2), abs(s0)), e2_max=abs(s0) + lam * e1_max)


@dataclass(frozen=True)
class Design:
    """A sliding-mode design and the numbers behind it (SI units).

    Attributes:
        case: "A" (atan law, permissible error), "B" (sgn law, initial condition) or "C" (atan law on B's set).
        law: "atan" or "sgn".
        lam: slope lambda of s = e2 + lambda e1, 1/s.
        e_per: permissible |e1| (Eq. 24), rad; NaN where not used.
        delta: boundary layer |s| <= delta (Eq. 24), rad/s; NaN where not used.
        beta: the factor of Eq. 19 (NaN for sgn).
        alpha: margin used to round the gain.
        h: the bound of Eq. 6, N m.
        F_max, TL_max, J_max, e2_max, v_max: the terms of h (see :class:`HBound`).
        k_bound: the smallest admissible gain (Eq. 6 for sgn, Eq. 16/19 with alpha = 1 for atan), N m.
        k: the gain used, N m.
        gamma: slope of the atan law (Eq. 20), s/rad; NaN for sgn.
        attractive: whether k exceeds the Eq. 16 bound pi h / (2 atan(gamma delta)) (atan) or h (sgn).
        s0, e1_max: Theta's bounds for case B/C (NaN for A).
        paper: the paper's printed values for this case.
    """

    case: str
    law: str
    lam: float
    e_per: float
    delta: float
    beta: float
    alpha: float
    h: float
    F_max: float
    TL_max: float
    J_max: float
    e2_max: float
    v_max: float
    k_bound: float
    k: float
    gamma: float
    attractive: bool
    s0: float
    e1_max: float
    paper: dict[str, float]

    def as_dict(self) -> dict[str, object]:
        """Plain dict for JSON."""
        return asdict(self)


def design_case(
    case: str,
    *,
    box: UncertaintyBox | None = None,
    lam: float = 25.0,
    e_per: float = PAPER_E_PER,
    beta: float = 1.25,
    alpha: float = DEFAULT_ALPHA,
    e0: tuple[float, float] = (0.035, 0.0),
    reference_bounds: tuple[float, float] = (VD_MAX, AD_MAX),
) -> Design:
    """The paper's designs, computed from the box rather than typed in.

    Args:
        case: "A": atan law keeping the error in Δδ with |e1| < e_per (Appendix A);
            "B": sgn law for the initial error ``e0`` via Theta (Appendix B);
            "C": B's gain times beta with A's atan slope (Eq. 35).
        box: uncertainty box (default: Table 1 nominal, ±20 % on J, Fs, Fc, sigma, T_L).
        lam: slope of the switching function, 1/s.
        e_per: permissible steady-state |e1| (case A and C), rad.
        beta: Eq. 19's factor (> 1).
        alpha: margin above the bound before rounding up to 2 significant digits (>= 1).
        e0: initial error (e1, e2) for case B and C, (rad, rad/s).
        reference_bounds: (max |v_d|, max |a_d|) of the reference tracked, (rad/s, rad/s^2) (Eq. 29's: 1, 12 pi;
            :attr:`smc_mujoco.sim.scenario.Scenario.reference_bounds` for a scenario's own).
    """
    case = require_choice("case", case, ("A", "B", "C"))
    vd_max, ad_max = reference_bounds
    refb = {"vd_max": vd_max, "ad_max": ad_max}
    box = box if box is not None else UncertaintyBox()
    lam = require_positive("lambda", lam)
    e_per = require_positive("e_per", e_per)
    if not (math.isfinite(beta) and beta > 1.0):
        raise UsageError(f"beta={beta!r} must be > 1 (Eq. 19-20)")
    round_gain(1.0, alpha)  # validates alpha
    nan = math.nan
    if case == "A":
        delta = boundary_layer(lam, e_per)
        # |e2| <= |s| + lambda |e1| <= 2 delta in Delta_delta
        hb = servo_h(box, lam=lam, e2_max=2.0 * delta, **refb)
        gamma = gamma_for(beta, delta)
        k_bound = beta * hb.h  # Eq. 19 with alpha = 1 (equal to Eq. 16's bound at this gamma)
        k = round_gain(k_bound, alpha)
        return Design(
            case="A", law="atan", lam=lam, e_per=e_per, delta=delta, beta=beta, alpha=alpha,
            h=hb.h, F_max=hb.F_max, TL_max=hb.TL_max, J_max=hb.J_max, e2_max=hb.e2_max, v_max=hb.v_max,
            k_bound=k_bound, k=k, gamma=gamma, attractive=k > atan_gain_bound(hb.h, gamma, delta),
            s0=nan, e1_max=nan, paper=PAPER_DESIGNS["A"],
        )  # fmt: skip
    th = theta_bounds(e0, lam)
    hb = servo_h(box, lam=lam, e2_max=th.e2_max, **refb)
    k_b = round_gain(hb.h, alpha)  # Eq. 6: k > h
    if case == "B":
        return Design(
            case="B", law="sgn", lam=lam, e_per=nan, delta=nan, beta=nan, alpha=alpha,
            h=hb.h, F_max=hb.F_max, TL_max=hb.TL_max, J_max=hb.J_max, e2_max=hb.e2_max, v_max=hb.v_max,
            k_bound=hb.h, k=k_b, gamma=nan, attractive=k_b > hb.h,
            s0=th.s0, e1_max=th.e1_max, paper=PAPER_DESIGNS["B"],
        )  # fmt: skip
    delta = boundary_layer(lam, e_per)
    gamma = gamma_for(beta, delta)
    k_bound = beta * k_b  # the paper scales the sgn gain: k = 45 * 1.25
    k = round_gain(k_bound, 1.0)
    return Design(
        case="C", law="atan", lam=lam, e_per=e_per, delta=delta, beta=beta, alpha=alpha,
        h=hb.h, F_max=hb.F_max, TL_max=hb.TL_max, J_max=hb.J_max, e2_max=hb.e2_max, v_max=hb.v_max,
        k_bound=k_bound, k=k, gamma=gamma, attractive=k > atan_gain_bound(hb.h, gamma, delta),
        s0=th.s0, e1_max=th.e1_max, paper=PAPER_DESIGNS["C"],
    )  # fmt: skip


@lru_cache(maxsize=256)
def case_design(
    case: str, box: UncertaintyBox, lam: float, e0: tuple[float, float] = (0.035, 0.0),
    vd_max: float = VD_MAX, ad_max: float = AD_MAX, e_per: float = PAPER_E_PER,
) -> Design:  # fmt: skip
    """:func:`design_case` with the paper's beta and alpha, computed once per argument set.

    Designs are pure functions of their arguments (a frozen box, numbers), so every caller that
    needs the design of one case (its sets, its gain check, the invariance check's bound) shares
    one computation instead of repeating it.

    Args:
        case: "A", "B" or "C".
        box: uncertainty box the design covers.
        lam: slope of the switching function, 1/s.
        e0: initial error (e1, e2) of cases B and C, (rad, rad/s).
        vd_max: bound on |v_d| of the reference, rad/s (Eq. 29's: 1).
        ad_max: bound on |a_d| of the reference, rad/s^2 (Eq. 29's: 12 pi).
        e_per: permissible |e1| (cases A and C), rad (the paper's pi/3600).
    """
    return design_case(case, box=box, lam=lam, e_per=e_per, e0=e0, reference_bounds=(vd_max, ad_max))


def scenario_design(scenario) -> Design:
    """The design of the scenario's case over its own box, lambda, e_per, design e(0) and reference bounds.

    Every verdict that needs a scenario's design (its sets, its gain condition, the sufficient bound)
    takes it from here, so a design read from an experiment file is judged with its own numbers.

    Args:
        scenario: a :class:`~smc_mujoco.servo.scenario.Scenario` with a case "A", "B" or "C".

    Raises:
        UsageError: a scenario without a case, or a bound that is not finite.
    """
    return case_design(
        scenario.case, scenario.box, scenario.lam, scenario.design_e0, *scenario.reference_bounds, scenario.e_per
    )


@dataclass(frozen=True)
class GainCheck:
    """Whether a scenario's gain meets the attractiveness condition of its design case.

    Attributes:
        ok: True when k exceeds the bound.
        k: the scenario's gain, N m.
        k_needed: the bound k must exceed (Eq. 6 for sgn; Eq. 16 and its analogues for the smooth laws), N m.
        h: the Eq. 6 bound of the case's set, N m.
        condition: the inequality in words, for messages.
    """

    ok: bool
    k: float
    k_needed: float
    h: float
    condition: str


def gain_check(scenario) -> GainCheck | None:
    """Check ``scenario.k`` against its case's condition (None for a scenario without a case).

    sgn: ``k > h`` (Eq. 6). atan: ``k > pi h / (2 atan(gamma delta))`` (Eq. 16); sat and tanh:
    ``k phi(gamma delta) > h`` with phi their shape, the same argument as Eq. 16. The case fixes
    the set (and so h): A and C use Δδ's boundary layer delta = lambda e_per; B and C take
    h over the set of the design's e(0) (:attr:`~smc_mujoco.servo.scenario.Scenario.design_e0`), and in case B
    over Theta of the run's own e(0) too where that is larger. h takes the bounds of the scenario's own
    reference and delta its own e_per.

    Args:
        scenario: the closed loop (:class:`~smc_mujoco.servo.scenario.Scenario`): its case, law, k, gamma,
            lambda, e(0), box and reference.

    Returns:
        the check (condition met, k, the gain needed, h, the condition's text), or None without a case.
    """
    if scenario.case not in ("A", "B", "C"):
        return None
    try:
        d = scenario_design(scenario)
        if scenario.case == "B" and scenario.theta_start != scenario.design_e0:
            # case B claims Theta of the run's own e(0) too: h over the larger of the two sets
            th = scenario.theta_start
            own = case_design("B", scenario.box, scenario.lam, th, *scenario.reference_bounds, scenario.e_per)
            d = max(d, own, key=lambda x: x.h)
    except UsageError:  # a bound that is not finite: no gain meets it
        return GainCheck(False, scenario.k, math.inf, math.inf, "a finite bound h (Eq. 6)")
    if scenario.law == "sgn":
        return GainCheck(scenario.k > d.h, scenario.k, d.h, d.h, "k > h (Eq. 6)")
    delta = d.delta if math.isfinite(d.delta) else boundary_layer(scenario.lam, scenario.e_per)
    # |u(delta)| / k: the law's own shape at the edge of the boundary layer (2/pi atan(gamma delta) for atan)
    shape = -float(smc_control(delta, scenario.law_id, 1.0, scenario.gamma, math.inf))
    need = d.h / shape
    cond = (
        "k > pi h / (2 atan(gamma delta)) (Eq. 16)" if scenario.law == "atan" else f"k {scenario.law}(gamma delta) > h"
    )
    return GainCheck(scenario.k > need, scenario.k, need, d.h, cond)
