"""The up-front estimate of a simulation: steps, memory and rough time on this machine, and what is refused.

Every command that simulates asks :func:`require` before it runs anything (and before it writes
anything): a run whose recordings would not fit in half of the available memory, or that would take
longer than :data:`MAX_SECONDS` here, is a :class:`~smc_mujoco.errors.UsageError` that names the numbers
(exit 2). The engines ask again for each batch they prepare, so the library refuses the same runs.

The time is rough on purpose: plant-steps over :data:`RATES` (per core, from ``scripts/bench.py`` on a
2-core machine, rounded down: the ODE's 1000-plant batch ran 7e6 plant-steps/s per thread, MuJoCo's
7.7e5) times the cores the run uses. It tells a run of minutes from one of days, nothing finer.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

from smc_mujoco.errors import UsageError

#: Bytes held per recorded sample per plant (x, v, u, F recorded; x_d, v_d, e1, e2, s derived).
BYTES_PER_SAMPLE = 9 * 8
#: Plant-steps per second and core, by engine (rough; see the module docstring).
RATES: dict[str, float] = {"ode": 5e6, "mujoco": 5e5}
#: The longest a run may take by the estimate, s (one day).
MAX_SECONDS = 24 * 3600.0
#: Estimates at least this long (s) are said on stderr before the run starts.
ANNOUNCE_SECONDS = 30.0


def available_cores() -> int:
    """The cores this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def available_bytes() -> int:
    """Memory available to a new allocation (MemAvailable), bytes; 8 GiB where the system does not say."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_AVPHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return 8 * 2**30


def duration_text(seconds: float) -> str:
    """``42 s``, ``3.5 min``, ``2.1 h``, ``3.4 days``: a duration as people say it.

    Args:
        seconds: the duration, s.
    """
    if seconds < 90:
        return f"{seconds:.2g} s"
    if seconds < 5400:
        return f"{seconds / 60:.2g} min"
    if seconds < 2 * 86400:
        return f"{seconds / 3600:.2g} h"
    return f"{seconds / 86400:.2g} days"


@dataclass(frozen=True)
class Estimate:
    """What a run will take, before it runs.

    Attributes:
        what: the run, for messages ("montecarlo", "the recording").
        runs: plants simulated in all.
        steps: integration steps of each run.
        samples: recorded samples of each run (steps / stride + 1).
        in_memory: plants whose recordings are held at once (a batch, or a batch per worker).
        engine: "ode" or "mujoco" (its rate in :data:`RATES`).
        cores: cores the runs share.
    """

    what: str
    runs: int
    steps: int
    samples: int
    in_memory: int
    engine: str = "ode"
    cores: int = 1

    @property
    def plant_steps(self) -> float:
        """Steps of every run together."""
        return float(self.runs) * float(self.steps)

    @property
    def bytes(self) -> int:
        """Memory of the recordings held at once, bytes."""
        return int(self.samples) * int(self.in_memory) * BYTES_PER_SAMPLE

    @property
    def seconds(self) -> float:
        """Rough wall time here, s."""
        return self.plant_steps / (RATES.get(self.engine, RATES["mujoco"]) * max(1, self.cores))

    def line(self) -> str:
        """The estimate in one line: runs, steps, memory, time."""
        return (
            f"{self.runs} run(s) x {self.steps} steps = {self.plant_steps:.3g} plant-steps, "
            f"{self.bytes / 2**20:.3g} MiB of recordings at once, about {duration_text(self.seconds)} "
            f"on {self.cores} core(s) here"
        )


def require(est: Estimate, say=None) -> Estimate:
    """``est`` if the run fits in memory and time; UsageError naming the numbers otherwise.

    Args:
        est: the run's estimate.
        say: prints one progress line (the estimate is said when it reaches :data:`ANNOUNCE_SECONDS`); None:
            nothing is said.

    Raises:
        UsageError: recordings over half of the available memory, or an estimated time over :data:`MAX_SECONDS`.
    """
    avail = available_bytes()
    if est.bytes > avail // 2:
        raise UsageError(
            f"the {est.what} needs {est.samples} samples x {est.in_memory} plants = {est.bytes / 2**30:.1f} GiB, "
            f"more than half of the {avail / 2**30:.1f} GiB available; shorten the duration, lengthen dt or record "
            "every n-th step"
        )
    if not math.isfinite(est.seconds) or est.seconds > MAX_SECONDS:
        rate = RATES.get(est.engine, RATES["mujoco"])
        raise UsageError(
            f"the {est.what} needs {est.runs} run(s) x {est.steps} steps = {est.plant_steps:.3g} plant-steps: about "
            f"{duration_text(est.seconds)} on {est.cores} core(s) here (at {rate:.2g} plant-steps/s a core), more "
            f"than the {duration_text(MAX_SECONDS)} a run may take; lengthen dt, shorten the duration or run fewer "
            "plants"
        )
    if say is not None and est.seconds >= ANNOUNCE_SECONDS:
        say(f"estimate: {est.line()}")
    return est
