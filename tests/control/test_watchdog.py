"""The stall watchdog trips once per stall on its own clock and re-arms on the next kick."""

from fetchd.clock import ManualClock
from fetchd.control.watchdog import StallWatchdog


def test_trips_after_timeout_once_and_rearms():
    wall = ManualClock()
    trips = []
    wd = StallWatchdog(0.2, trips.append, clock=wall)
    assert wd.check() is False          # not armed before the first kick
    wd.kick()
    wall.advance(0.19)
    assert wd.check() is False
    wall.advance(0.02)
    assert wd.check() is True
    assert trips and trips[0] >= 0.2
    wall.advance(1.0)
    assert wd.check() is False          # one reaction per stall episode
    wd.kick()
    wall.advance(0.25)
    assert wd.check() is True
    assert wd.trips == 2


def test_thread_trips_on_real_clock():
    import threading
    tripped = threading.Event()
    wd = StallWatchdog(0.05, lambda s: tripped.set())
    wd.kick()
    wd.start()
    try:
        assert tripped.wait(2.0)
    finally:
        wd.stop()
