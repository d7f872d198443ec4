"""What the theory does not cover in a run, as Python warnings: the library and every command give them.

:func:`design_messages` lists, in words, each condition of the design that a scenario does not meet;
:func:`warn_design` issues them as :class:`DesignWarning` (a :class:`UserWarning`), so a library user of
:func:`smc_mujoco.simulate` sees them like any Python warning and the command line prints each as one line
(``smc-mujoco: warning: ...``). The run goes on: a warning says that the sets' guarantees do not hold
for it, not that it is wrong to run.

* the gain misses its case's attractiveness condition (Eq. 6 / 16), or meets it within :data:`NO_MARGIN`;
* the actuator limit is below the gain (u_max < k): the law saturates before it reaches k;
* e(0) lies outside the case's starting set (Δδ for case A, Ω for B and C);
* a sampled controller beyond the hold bound proved for the starting set (:mod:`smc_mujoco.theory.hold`:
  the band condition of :mod:`smc_mujoco.theory.sampled`), or one whose implicit law no hold bound covers.
"""

from __future__ import annotations

import warnings

#: A gain within this fraction above what its condition needs is said to have no margin.
NO_MARGIN = 0.01


class DesignWarning(UserWarning):
    """A condition of the theory that the run does not meet: the sets' invariance is not guaranteed for it."""


def design_messages(sc) -> list[str]:
    """One message for each thing the theory does not cover in this scenario (see the module docstring).

    Args:
        sc: the scenario (:class:`~smc_mujoco.servo.scenario.Scenario`).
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
        from smc_mujoco.theory.hold import hold_bound

        bound = hold_bound(sc)
        if bound is not None and bound.verdict != "within":
            out.append(bound.line())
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


def hold_bound_text(sc) -> str:
    """The hold bound of the scenario's sampled controller in one line (:mod:`smc_mujoco.theory.hold`), or ""."""
    from smc_mujoco.theory.hold import hold_bound

    bound = hold_bound(sc)
    return "" if bound is None else bound.line()


__all__ = ["NO_MARGIN", "DesignWarning", "design_messages", "hold_bound_text", "warn_design"]
