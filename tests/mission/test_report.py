"""The per-job report: the summary a person reads, the pictures beside it."""

from __future__ import annotations

import json

import pytest

from fetchd.drivers.types import Pose2D
from fetchd.mission.person_search import PersonSearch
from fetchd.mission.report import write_report


class _Nav:
    def goto(self, x, y):
        pass

    def approach(self, target, mode):
        pass

    def lookout_scores(self, spots, towards):
        return [2 for _ in spots]


def _job(tmp_path):
    return {"id": 7, "command": {"action": "fetch", "object": "banana"}, "state": "FAILED",
            "outcome": "failed", "cause": "timeout", "reason": "RETURN ran past", "durations": {"RETURN": 600.0},
            "transitions": [{"phase": "LISTEN"}, {"phase": "RETURN"}, {"phase": "FAILED"}], "attempts": []}


def test_a_report_holds_the_summary_the_pictures_and_where_a_person_search_looked(tmp_path):
    pic = tmp_path / "map-1.png"
    pic.write_bytes(b"png")
    search = PersonSearch(_Nav(), lambda: Pose2D(0.0, 0.0, 0.0), "person:astronaut", "mapped", lambda: False)
    search.start([{"class": "person", "world": [3.0, 0.0, 0.4], "confirmed": True}])
    folder = write_report(tmp_path / "state", _job(tmp_path), [str(pic), str(pic), str(tmp_path / "gone.png")],
                          person_searches=[search.to_dict()])
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["phases"] == ["LISTEN", "RETURN", "FAILED"] and summary["pictures"] == ["map-1.png"]
    (looked,) = summary["person_searches"]
    assert looked["looks"] == 1 and looked["people"][0]["x"] == 3.0
    assert any("going to (1.50, 0.00)" in n for n in looked["notes"])
    plain = write_report(tmp_path / "state2", _job(tmp_path), [])
    assert "person_searches" not in json.loads((plain / "summary.json").read_text())


def test_a_report_of_no_job_is_refused(tmp_path):
    with pytest.raises(ValueError, match="no such job"):
        write_report(tmp_path, None, [])
