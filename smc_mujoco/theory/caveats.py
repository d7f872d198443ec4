"""What the theory does not cover in a run, as Python warnings: the library and every command give them.

:func:`design_messages` lists, in words, each condition of the design that a scenario does not meet;
:func:`warn_design` issues them as :class:`DesignWarning` (a :class:`UserWarning`), so a library user of
:func:`smc_mujoco.simulate` sees them like any Python warning and the command line prints each as one line
(``smc-mujoco: warning: ...``). The run goes on: a warning says that the sets' guarantees do not hold
for it, not that it is wrong to run.

* the gain misses its case's attractiveness condition (Eq. 6 / 16), or meets it within :data:`NO_MARGIN`;
* the actuator limit is below the gain (u_max < k): the law saturates before it reaches k;
* e(0) lies outside the case's starting set (Δδ for case A, Ω for B and C);
* a sampled controller whose hold period the band condition of :mod:`smc_mujoco.theory.sampled` does not
  prove for the starting set (or that has a sliding face, which a held sgn law crosses).
"""

from __future__ import annotations

import warnings
from functools import lru_cache

from smc_mujoco.errors import UsageError

#: A gain within this fraction above what its condition needs is said to have no margin.
NO_MARGIN = 0.01
#: Box evaluations per side the hold-period check may spend (it is a warning, not a proof of record).
HOLD_BUDGET = 2000


class DesignWarning(UserWarning):
    """A condition of the theory that the run does not meet: the sets' invariance is not guaranteed for it."""


def design_messages(sc) -> list[str]:
    """One message for each thing the theory does not cover in this scenario (see the module docstring).

    Args:
        sc: the scenario (:class:`~smc_mujoco.sim.scenario.Scenario`).
    """
    from smc_mujoco.theory.design import gain_check
    from smc_mujoco.theory.sets import case_sets

    out = []
    check = gain_check(sc)
    if check is not None and not check.ok:
        out.append(
            f"k={sc.k:g} does not meet {check.condition}: k must exceed {check.k_needed:.4g} N m for case {sc.case} "
            f"(h = {check.h:.4g}); the sets of the design are not guaranteed"
        )
    elif check is not None and sc.k < (1.0 + NO_MARGIN) * check.k_needed:
        out.append(
            f"k={sc.k:g} meets {check.condition} with no margin: it needs {check.k_needed:.4g} N m "
            f"({100 * (sc.k / check.k_needed - 1):.2g} % below k, less than {100 * NO_MARGIN:g} %); "
            "a plant slightly outside the box breaks it"
        )
    if sc.u_max < sc.k:
        need = f" (h = {check.h:.4g} N m)" if check is not None else ""
        out.append(
            f"u_max={sc.u_max:g} N m is below k={sc.k:g} N m: the actuator saturates before the law reaches its gain, "
            f"so the design's condition, proved for k, fails under saturation{need}"
        )
    # Theta (case B) is built from e(0) itself and always holds it: the case's start set is the one to check
    cs = case_sets(sc)
    if cs is not None and not bool(cs.start.in_closure(sc.e0[0], sc.e0[1])):
        st = cs.start
        out.append(f"e0={sc.e0[0]:g},{sc.e0[1]:g} is outside {st.name} ({st.label}); its invariance says nothing here")
    if cs is not None and sc.sample_rate is not None:
        why = _hold_not_proved(sc.replace(e0=sc.design_e0, theta_e0=None, name="hold"), cs.start.name)
        if why:
            out.append(f"sample_rate={sc.sample_rate:g} Hz: {why}")
    return out


def warn_design(sc, *, stacklevel: int = 2) -> list[str]:
    """Issue :func:`design_messages` as :class:`DesignWarning` s; returns the messages.

    Args:
        sc: the scenario.
        stacklevel: as :func:`warnings.warn`'s, counted from the caller.
    """
    messages = design_messages(sc)
    for m in messages:
        warnings.warn(m, DesignWarning, stacklevel=stacklevel + 1)
    return messages


def _hold_not_proved(sc, set_name: str) -> str:
    """Why the start set is not proved under the scenario's hold period ("" when it is)."""
    return _hold_cached(sc, set_name)


@lru_cache(maxsize=64)
def _hold_cached(sc, set_name: str) -> str:
    from smc_mujoco.theory.certify import law_of
    from smc_mujoco.theory.enclosures import enclosure_of
    from smc_mujoco.theory.regions import exact_sets, plants_of
    from smc_mujoco.theory.sampled import prove_held

    st = next((s for s in exact_sets(sc) if s.name == set_name), None)
    if st is None:
        return ""
    period = 1.0 / sc.sample_rate
    try:
        res = prove_held(st, law_of(sc), plants_of(sc.box), enclosure_of(sc.reference), period, budget=HOLD_BUDGET)
    except UsageError as exc:
        return f"no hold period is proved for {set_name} ({exc})"
    if res.verdict == "proved":
        return ""
    why = res.reason or f"{set_name}'s e1 faces do not hold"
    return f"{set_name} is not proved under a hold of {period:.4g} s ({why}); its invariance says nothing here"


def hold_bound_text(sc) -> str:
    """The hold the scenario's start set is proved for, in words (for commands that print it), or why none is."""
    if sc.case not in ("A", "B", "C") or sc.sample_rate is None:
        return ""
    from smc_mujoco.theory.sets import case_sets

    name = case_sets(sc).start.name
    why = _hold_not_proved(sc.replace(e0=sc.design_e0, theta_e0=None, name="hold"), name)
    period = 1.0 / sc.sample_rate
    return why or f"{name} is proved under a hold of {period:.4g} s ({sc.sample_rate:g} Hz)"


__all__ = ["NO_MARGIN", "DesignWarning", "design_messages", "hold_bound_text", "warn_design"]
