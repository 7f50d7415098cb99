"""The delivery judge reads the truth once the released object has come to rest."""

from __future__ import annotations

import pytest

from fetchd.sim_driver.delivery import SETTLE_LIMIT, settled_truth


def _falling(land_at: float, step: float = 0.1):
    """Truth reads of a banana falling 1 m/s from z = 0.5 until ``land_at`` s, then resting."""
    t = {"now": 0.0}

    def read():
        t["now"] += step
        z = max(0.1, 0.5 - min(t["now"], land_at))
        return {"time": t["now"], "objects": [{"name": "banana_1", "x": 1.0, "y": 2.0, "z": z},
                                               {"name": "cup_1", "x": 0.0, "y": 0.0, "z": 0.0}]}
    return read


def test_the_truth_is_read_after_the_object_lands():
    truth = settled_truth(_falling(0.4), poll=0.0)
    assert truth["objects"][0]["z"] == pytest.approx(0.1)
    assert truth["time"] >= 0.4 + 0.5 - 1e-9            # one still window after landing


def test_an_object_that_never_rests_is_judged_after_the_limit():
    t = {"now": 0.0}

    def rolling():
        t["now"] += 0.01
        return {"time": t["now"], "objects": [{"name": "ball", "x": 0.2 * t["now"], "y": 0.0, "z": 0.0}]}
    truth = settled_truth(rolling, poll=0.0)
    assert SETTLE_LIMIT <= truth["time"] < SETTLE_LIMIT + 0.6


def test_a_clock_that_stands_still_does_not_hang_the_judge():
    reads = []

    def read():
        reads.append(1)
        return {"time": 5.0, "objects": []}
    assert settled_truth(read, poll=0.0)["time"] == 5.0 and len(reads) > 1
