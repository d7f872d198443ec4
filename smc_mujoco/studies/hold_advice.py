"""``design --sample-rate``: the largest hold period that keeps the design's sets, with its proof or a falsifying run.

:func:`advise` takes the design as a sampled scenario and gives the hold bound of its start set
(:func:`smc_mujoco.theory.hold.hold_bound`: the largest period the band condition proves, and whether the
asked rate is within it). Where the asked rate is not proved it simulates the asked rate from the start
set's corners (:data:`CORNER_FRACTION` of each bound, and the design's start if it lies in the set) on the
nominal plant, over
at most :data:`RUN_S`, and where one of those runs leaves the start set it gives that run as a replay
command: a falsification of the asked rate. No run leaving says only that none was found.
"""

from __future__ import annotations

import itertools
import shlex
from dataclasses import asdict, dataclass

#: Where the corner starts lie, as a fraction of the start set's bounds (inside, off its faces).
CORNER_FRACTION = 0.999
#: The longest run of the search, s.
RUN_S = 1.0


@dataclass(frozen=True)
class HoldAdvice:
    """What ``design --sample-rate`` says.

    Attributes:
        bound: the hold bound (:meth:`smc_mujoco.theory.hold.HoldBound.as_dict` with its ``text``).
        suggested_period: the largest hold period proved for the start set, s (0: none; NaN: not covered).
        suggested_rate_hz: the smallest controller rate that keeps it proved, Hz.
        falsified: a run at the asked rate that leaves the start set was found.
        replay: the command that replays that run ("" when none was found or none was needed).
        runs: how many runs the search simulated.
        text: the advice in one paragraph.
    """

    bound: dict
    suggested_period: float
    suggested_rate_hz: float
    falsified: bool
    replay: str
    runs: int
    text: str

    def as_dict(self) -> dict[str, object]:
        """Plain dict for JSON."""
        return asdict(self)


def corner_starts(st) -> list[tuple[float, float]]:
    """The corners, edge midpoints and centre of a bounded set in (e1, s), as initial errors (e1, e2).

    Args:
        st: the set (:class:`~smc_mujoco.theory.sets.ErrorSet` with ``e1_max``, ``s_lo``, ``s_hi``, ``lam``).
    """
    a = CORNER_FRACTION * st.e1_max
    lo, hi = CORNER_FRACTION * st.s_lo, CORNER_FRACTION * st.s_hi
    return [(e1, s - st.lam * e1) for e1, s in itertools.product((-a, 0.0, a), (lo, 0.5 * (lo + hi), hi))]


def advise(sc, replay_base: str) -> HoldAdvice:
    """The hold advice for the sampled design ``sc``.

    Args:
        sc: the design with the asked ``sample_rate`` (:class:`~smc_mujoco.servo.scenario.Scenario`, a design case).
        replay_base: the command-line words that name the design for ``simulate`` (``--config FILE`` or
            ``--scenario NAME --k ...``), which the replay command starts from.
    """
    from smc_mujoco.errors import UsageError
    from smc_mujoco.sim import ode
    from smc_mujoco.sim.verdicts import set_verdict
    from smc_mujoco.theory.hold import hold_bound
    from smc_mujoco.theory.sets import case_sets

    bound = hold_bound(sc)
    if bound is None:
        raise UsageError(f"{sc.name} has no design case, so no sets whose hold bound to suggest")
    info = {**bound.as_dict(), "text": bound.line()}
    rate = bound.largest_rate
    head = (f"largest hold period proved for {bound.set_name}: {bound.proved_period:.4g} s (a controller rate of at "
            f"least {rate:.4g} Hz), by the band condition; ")  # fmt: skip
    if bound.discretization == "implicit":
        head = ""
    if bound.verdict == "within":
        return HoldAdvice(info, bound.proved_period, rate, False, "", 0, head + bound.line())
    st = case_sets(sc).start
    starts = ([tuple(sc.e0)] if bool(st.in_closure(*sc.e0)) else []) + corner_starts(st)
    batch = [sc.replace(e0=e0, theta_e0=None, duration=min(sc.duration, RUN_S), name=f"{sc.name}-{i}")
             for i, e0 in enumerate(starts)]  # fmt: skip
    tr = ode.simulate(batch, tail_from=0.0)
    for i, e0 in enumerate(starts):
        v = set_verdict(tr, st, i)
        if v.get("inside"):
            continue
        replay = (f"smc-mujoco simulate {replay_base} --sample-rate {sc.sample_rate:g} --discretization "
                  f"{sc.discretization} --e0 {e0[0]!r},{e0[1]!r} --engine ode")  # fmt: skip
        when = v.get("first_exit")
        at = f" at t = {when:.4g} s" if when is not None else " between samples"
        text = (f"{head}at {sc.sample_rate:g} Hz the run from e0 = ({e0[0]:.4g}, {e0[1]:.4g}) on the nominal plant "
                f"leaves {st.name}{at}: falsified; replay: {replay}")  # fmt: skip
        return HoldAdvice(info, bound.proved_period, rate, True, shlex.join(shlex.split(replay)), len(starts), text)
    text = (f"{head}at {sc.sample_rate:g} Hz it is not proved ({bound.verdict}); no run from {st.name}'s corners "
            f"on the nominal plant ({len(starts)} runs of {min(sc.duration, RUN_S):g} s) left it, so none falsifies it")
    return HoldAdvice(info, bound.proved_period, rate, False, "", len(starts), text)


__all__ = ["CORNER_FRACTION", "RUN_S", "HoldAdvice", "advise", "corner_starts"]
