"""The control loop's true period on the sim clock, at the default physics rate and at a multiple of it.

A tick sleeps until the first physics step at or after its deadline, so the
loop's periods are whole numbers of steps. At 250 Hz (5 steps per 20 ms) a
50 Hz loop ticks exactly every 20 ms; at the default 240 Hz it ticks four
times at 20.83 ms and once at 16.67 ms, 50 Hz on average over every 5 ticks
(absolute deadlines do not drift). ``status``' ``measured_hz`` is the mean rate
(50); ``median_hz``, the median period's inverse, says 48. bench/sim_speed.py
prints both.
"""

from __future__ import annotations

import pytest

from fetchd.control.loop import ControlLoop

from .helpers import lab, make_sim


def _tick_starts(physics_hz: float, ticks: int) -> tuple[list[float], dict]:
    sim = make_sim(lab(), physics_hz=physics_hz)
    try:
        starts: list[float] = []
        loop = ControlLoop(sim.clock, 50.0, starts.append)
        for _ in range(ticks):
            loop.step()
        return starts, loop.stats.to_dict()
    finally:
        sim.close()


def test_at_a_multiple_of_the_loop_rate_every_period_is_exact():
    starts, stats = _tick_starts(250.0, 51)
    periods = [b - a for a, b in zip(starts, starts[1:])]
    assert all(p == pytest.approx(0.02, abs=1e-9) for p in periods)
    assert stats["measured_hz"] == pytest.approx(50.0) and stats["overruns"] == 0


def test_at_240_hz_the_periods_are_whole_steps_and_average_the_nominal_rate():
    starts, stats = _tick_starts(240.0, 51)
    steps = [round((b - a) * 240) for a, b in zip(starts, starts[1:])]
    assert steps[:5] == [5, 5, 5, 5, 4] and steps == steps[:5] * 10
    assert (starts[-1] - starts[0]) == pytest.approx(50 * 0.02, abs=1e-9), "50 Hz on average: no drift"
    assert stats["measured_hz"] == pytest.approx(50.0, abs=0.05), "status reports the true (mean) rate"
    assert stats["median_hz"] == pytest.approx(48.0), "the median period's inverse is not the mean rate"
