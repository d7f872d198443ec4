"""The up-front estimate: steps, memory and rough time of a run; said when long, refused when it cannot finish or
fit."""

from __future__ import annotations

import pytest

from smc_mujoco.errors import UsageError
from smc_mujoco.sim import budget
from smc_mujoco.sim.budget import Estimate, duration_text, require


def test_the_estimate_counts_plant_steps_memory_and_time():
    est = Estimate("montecarlo run", runs=1032, steps=47_000, samples=2001, in_memory=1000, engine="ode", cores=2)
    assert est.plant_steps == 1032 * 47_000
    assert est.bytes == 2001 * 1000 * 72  # 9 float64 per recorded sample and plant
    assert est.seconds == pytest.approx(1032 * 47_000 / (2 * 5e6), rel=1e-12)
    mujoco = Estimate("x", runs=1032, steps=47_000, samples=2001, in_memory=1000, engine="mujoco", cores=2)
    assert mujoco.seconds == pytest.approx(10 * est.seconds, rel=1e-12)  # MuJoCo's rate is a tenth of the ODE's
    assert est.line() == (
        "1032 run(s) x 47000 steps = 4.85e+07 plant-steps, 137 MiB of recordings at once, about 4.9 s on 2 core(s) here"
    )


@pytest.mark.parametrize(
    ("seconds", "text"), [(42.0, "42 s"), (210.0, "3.5 min"), (7560.0, "2.1 h"), (293_760.0, "3.4 days")]
)
def test_durations_read_as_people_say_them(seconds, text):
    assert duration_text(seconds) == text


def test_a_run_longer_than_a_day_is_refused_with_its_numbers():
    est = Estimate("montecarlo run", runs=1032, steps=2_000_000_000, samples=2001, in_memory=1000, cores=2)
    with pytest.raises(UsageError, match=r"^the montecarlo run needs 1032 run\(s\) x 2000000000 steps = 2\.06e\+12 "
                       r"plant-steps: about 2\.4 days on 2 core\(s\) here \(at 5e\+06 plant-steps/s a core\), more "
                       r"than the 24 h a run may take; lengthen dt"):  # fmt: skip
        require(est)
    day = Estimate("x", runs=1, steps=int(budget.MAX_SECONDS * 5e6), samples=1, in_memory=1)
    assert require(day) is day  # exactly a day at one core: allowed


def test_recordings_over_half_the_memory_are_refused(monkeypatch):
    monkeypatch.setattr(budget, "available_bytes", lambda: 2 * 2**30)
    fits = Estimate("recording", runs=1, steps=10, samples=2**30 // 72, in_memory=1)
    assert require(fits) is fits
    over = Estimate("recording", runs=1, steps=10, samples=2**30 // 72 + 1, in_memory=1)
    with pytest.raises(UsageError, match=r"^the recording needs 14913081 samples x 1 plants = 1\.0 GiB, more than half "
                       r"of the 2\.0 GiB available; shorten the duration"):  # fmt: skip
        require(over)


def test_a_long_estimate_is_said_before_the_run_and_a_short_one_is_not():
    said: list[str] = []
    short = Estimate("x", runs=10, steps=1000, samples=1001, in_memory=10)
    require(short, said.append)
    assert said == []
    long = Estimate("x", runs=10, steps=int(budget.ANNOUNCE_SECONDS * 5e6 / 10), samples=101, in_memory=10)
    require(long, said.append)
    assert said == [f"estimate: {long.line()}"] and "about 30 s on 1 core(s) here" in said[0]
