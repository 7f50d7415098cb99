"""Control loop timing on an injected clock: absolute deadlines, skip-ahead, statistics."""

import pytest

from fetchd.clock import ManualClock
from fetchd.control.loop import ControlLoop


def test_ticks_land_on_absolute_deadlines():
    clock = ManualClock(10.0)
    stamps = []
    loop = ControlLoop(clock, 50.0, stamps.append)
    for _ in range(5):
        loop.step()
    assert stamps == pytest.approx([10.0, 10.02, 10.04, 10.06, 10.08])
    assert loop.stats.ticks == 5
    assert loop.stats.overruns == 0


def test_jitter_does_not_accumulate_into_drift():
    clock = ManualClock(0.0)
    stamps = []

    def tick(now):
        stamps.append(now)
        clock.advance(0.013)  # a slow-but-in-time tick (13 ms of a 20 ms period)

    loop = ControlLoop(clock, 50.0, tick)
    for _ in range(100):
        loop.step()
    assert stamps[-1] == pytest.approx(99 * 0.02)
    assert loop.stats.overruns == 0
    summary = loop.stats.to_dict()
    assert summary["exec_p50_ms"] == pytest.approx(13.0)
    assert summary["p50_ms"] == pytest.approx(20.0)
    assert summary["period_error_max_ms"] == pytest.approx(0.0, abs=1e-6)


def test_overrun_skips_ahead_and_counts_missed_deadlines():
    clock = ManualClock(0.0)
    stamps = []

    def tick(now):
        stamps.append(now)
        if len(stamps) == 2:
            clock.advance(0.05)  # this tick overruns 0.04 and 0.06

    loop = ControlLoop(clock, 50.0, tick)
    for _ in range(4):
        loop.step()
    # tick 2 starts at 0.02 and ends at 0.07: deadlines 0.04 and 0.06 are skipped
    assert stamps == pytest.approx([0.0, 0.02, 0.08, 0.10])
    assert loop.stats.overruns == 2
    assert loop.stats.to_dict()["max_ms"] == pytest.approx(60.0)


def test_rate_must_be_positive():
    with pytest.raises(ValueError, match="rate_hz"):
        ControlLoop(ManualClock(), 0.0, lambda now: None)


def test_exception_in_tick_ends_thread_and_is_kept():
    clock = ManualClock()

    def tick(now):
        raise RuntimeError("boom")

    loop = ControlLoop(clock, 50.0, tick)
    loop.run()
    assert isinstance(loop.error, RuntimeError)
