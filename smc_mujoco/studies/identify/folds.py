"""Which logs train a fit and which validate it: the fixed split and leave-one-trajectory-out.

The fixed split validates on every log whose trajectory is in ``holdout_trajectories`` or whose gain is
in ``holdout_gains`` (``[bench]``) and trains on the others, so that its held-out logs hold a motion and
a gain the fit never saw. Without those keys the rule is: hold out the last trajectory by name and,
with three gains or more, the second-lowest gain. Leave-one-trajectory-out makes one fold per
trajectory, trained on every other trajectory's logs and validated on its own.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from smc_mujoco.errors import UsageError
from smc_mujoco.sim.bench.logs import MeasuredLog
from smc_mujoco.sim.bench.plant import log_gain
from smc_mujoco.sim.bench.spec import BenchSpec


@dataclass(frozen=True)
class Fold:
    """One partition of the logs.

    Attributes:
        name: ``"split"`` (the fixed split) or ``"without <trajectory>"``.
        train: names of the training logs.
        validate: names of the held-out logs.
    """

    name: str
    train: tuple[str, ...]
    validate: tuple[str, ...]


def fixed_split(logs: Sequence[MeasuredLog], bench: BenchSpec) -> Fold:
    """The fixed split of the module docstring.

    Raises:
        UsageError: a held-out trajectory or gain that no log has, or a split without training or held-out logs.
    """
    trajectories = sorted({lg.trajectory for lg in logs})
    gains = sorted({log_gain(lg, bench) for lg in logs})
    held_t = bench.holdout_trajectories
    held_g = bench.holdout_gains
    if held_t is None and held_g is None:
        held_t = (trajectories[-1],) if len(trajectories) > 1 else ()
        held_g = (gains[1],) if len(gains) >= 3 else ()
    held_t, held_g = held_t or (), held_g or ()
    for name in held_t:
        if name not in trajectories:
            raise UsageError(f"[bench] holdout_trajectories names {name!r}, which no log has; the logs' trajectories: "
                             f"{', '.join(trajectories)}")  # fmt: skip
    for g in held_g:
        if g not in gains:
            raise UsageError(f"[bench] holdout_gains names {g:g}, which no log has; the logs' gains: "
                             f"{', '.join(f'{x:g}' for x in gains)}")  # fmt: skip
    held = [lg.name for lg in logs if lg.trajectory in held_t or log_gain(lg, bench) in held_g]
    train = [lg.name for lg in logs if lg.name not in held]
    if not held or not train:
        raise UsageError(
            f"the fixed split leaves {len(train)} training and {len(held)} held-out logs; it needs both (set "
            "[bench] holdout_trajectories / holdout_gains, or give logs of at least two trajectories)"
        )
    return Fold("split", tuple(train), tuple(held))


def leave_one_trajectory_out(logs: Sequence[MeasuredLog]) -> list[Fold]:
    """One fold per trajectory (none with fewer than two trajectories)."""
    trajectories = sorted({lg.trajectory for lg in logs})
    if len(trajectories) < 2:
        return []
    return [
        Fold(f"without {t}", tuple(lg.name for lg in logs if lg.trajectory != t),
             tuple(lg.name for lg in logs if lg.trajectory == t))
        for t in trajectories
    ]  # fmt: skip
