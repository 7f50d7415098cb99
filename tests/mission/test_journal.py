"""The job journal: its API, its errors, threads, and a machine run recorded action by action."""

from __future__ import annotations

import random
import sqlite3
import threading

import pytest

from fetchd.mission import inputs as I
from fetchd.mission import machine as M
from fetchd.mission.actions import PhaseChanged
from fetchd.mission.journal import Journal, JournalError, default_path, phase_durations
from fetchd.mission.outcome import MissionCause, MissionOutcome, Result

from .machine_helpers import Run, command

CMD = {"action": "bring", "object": "banana", "destination": {"kind": "home"}}


@pytest.fixture
def journal(tmp_path):
    with Journal(default_path(tmp_path / "state")) as j:
        yield j


def test_the_file_is_wal_with_full_sync_under_the_state_dir(journal, tmp_path):
    assert journal.path == tmp_path / "state" / "journal.sqlite3" and journal.path.exists()
    db = journal._db
    assert db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    assert db.execute("PRAGMA synchronous").fetchone()[0] == 2       # FULL


def test_a_job_records_its_transitions_attempts_outcome_and_durations(journal):
    jid = journal.start_job(CMD, created=1000.0)
    for phase, at in (("LISTEN", 10.0), ("SEARCH", 11.0), ("PLAN_GRASP", 40.0), ("SEARCH", 45.0),
                      ("PLAN_GRASP", 60.0), ("RETURN", 70.0), ("DELIVER", 90.0), ("DONE", 95.0)):
        journal.transition(jid, phase, at, {"why": phase.lower()})
    journal.attempt(jid, "research", 45.0, 1, "grasp not_held")
    journal.finish(jid, MissionOutcome(Result.DONE, MissionCause.DELIVERED, "delivered the banana", "DELIVER"),
                   finished=1095.0)
    job = journal.job(jid)
    assert job["command"] == CMD and job["created"] == 1000.0 and job["finished"] == 1095.0
    assert (job["state"], job["outcome"], job["cause"]) == ("DONE", "done", "delivered")
    assert [t["phase"] for t in job["transitions"]][-2:] == ["DELIVER", "DONE"]
    assert job["transitions"][3] == {"phase": "SEARCH", "at": 45.0, "elapsed": 35.0, "detail": {"why": "search"}}
    assert job["attempts"] == [{"kind": "research", "at": 45.0, "count": 1, "detail": "grasp not_held"}]
    assert job["durations"] == {"LISTEN": 1.0, "SEARCH": 29.0 + 15.0, "PLAN_GRASP": 5.0 + 10.0,
                                "RETURN": 20.0, "DELIVER": 5.0}


def test_jobs_lists_newest_first_with_a_limit(journal):
    ids = [journal.start_job({**CMD, "object": f"thing {i}"}) for i in range(5)]
    listed = journal.jobs(limit=3)
    assert [j["id"] for j in listed] == ids[::-1][:3]
    assert listed[0]["state"] == "LISTEN" and listed[0]["outcome"] is None
    with pytest.raises(JournalError, match="whole number >= 1"):
        journal.jobs(0)


def test_mark_interrupted_ends_every_unfinished_job_and_only_those(journal):
    done = journal.start_job(CMD)
    journal.transition(done, "LISTEN", 0.0)
    journal.finish(done, {"result": "cancelled", "cause": "cancelled", "reason": "cancelled", "phase": "LISTEN"})
    running = journal.start_job(CMD)
    journal.transition(running, "GRASP", 5.0)
    assert journal.mark_interrupted() == [running]
    job = journal.job(running)
    assert (job["outcome"], job["cause"], job["state"]) == ("interrupted", "interrupted", "GRASP")
    assert "during GRASP" in job["reason"] and "not resumed" in job["reason"]
    assert journal.job(done)["outcome"] == "cancelled"
    assert journal.mark_interrupted() == []


def test_bad_calls_say_what_is_wrong(journal):
    jid = journal.start_job(CMD)
    with pytest.raises(JournalError, match="no job 99"):
        journal.transition(99, "SEARCH", 1.0)
    with pytest.raises(JournalError, match="phase 'SNOOZE': must be one of LISTEN"):
        journal.transition(jid, "SNOOZE", 1.0)
    with pytest.raises(JournalError, match="only by mark_interrupted"):
        journal.finish(jid, {"result": "interrupted", "cause": "interrupted", "reason": "x", "phase": "LISTEN"})
    journal.finish(jid, {"result": "failed", "cause": "timeout", "reason": "slow", "phase": "LISTEN"})
    with pytest.raises(JournalError, match=f"job {jid} has already ended \\(failed\\)"):
        journal.transition(jid, "SEARCH", 2.0)
    assert journal.job(12345) is None


def test_a_closed_journal_refuses_calls_and_closes_twice(tmp_path):
    j = Journal(tmp_path / "j.sqlite3")
    j.close()
    j.close()
    with pytest.raises(JournalError, match="is closed"):
        j.jobs()


def test_a_journal_from_a_newer_fetchd_is_refused(tmp_path):
    path = tmp_path / "j.sqlite3"
    db = sqlite3.connect(path)
    db.execute("PRAGMA user_version=9")
    db.close()
    with pytest.raises(JournalError, match="schema version 9"):
        Journal(path)


def test_threads_writing_at_once_lose_nothing(journal):
    jobs = [journal.start_job(CMD) for _ in range(4)]
    errors: list[BaseException] = []
    go = threading.Barrier(len(jobs))

    def writer(jid: int) -> None:
        try:
            go.wait(timeout=10)
            for k in range(25):
                journal.transition(jid, "SEARCH" if k % 2 else "PLAN_GRASP", float(k))
                journal.attempt(jid, "research", float(k), k)
        except BaseException as exc:      # reported below, not lost in the thread
            errors.append(exc)

    threads = [threading.Thread(target=writer, args=(j,)) for j in jobs]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=60)
    assert not errors and not any(t.is_alive() for t in threads)
    for jid in jobs:
        job = journal.job(jid)
        assert len(job["transitions"]) == 25 and len(job["attempts"]) == 25


def test_a_machine_run_recorded_action_by_action_gives_every_transition(journal):
    """Seeded random runs of the machine, journalled through ``record``: the journal's
    transitions are exactly the PhaseChanged actions, and a finished run has its outcome."""
    rng = random.Random(14)
    for _ in range(6):
        jid = journal.start_job(command().to_dict())
        run = Run(job=jid)
        journal.record(run.actions)
        run.accept(command("cup", "person", name="Alice"))
        journal.record(run.last)
        for _ in range(30):
            if run.state.terminal:
                break
            inp = rng.choice([I.NavResult(run.seq, True, None, "ok"), I.NavResult(run.seq, False, "not_found", "no"),
                              I.ManipProgress(run.seq, "plan", 1), I.ManipResult(run.seq, "held", None, "ok"),
                              I.ManipResult(run.seq, "reached", None, "pose"), I.Pull(),
                              I.ManipResult(run.seq, "placed", None, "open"), I.Tick(), I.EStop(), I.EStopReset(),
                              I.Resume()])
            run.feed(inp, dt=rng.choice([0.5, 2.0, 30.0]))
            journal.record(run.last)
        expected = [(a.phase, a.at) for a in run.actions if isinstance(a, PhaseChanged)]
        job = journal.job(jid)
        assert [(t["phase"], t["at"]) for t in job["transitions"]] == expected
        if run.state.terminal:
            assert (job["outcome"], job["cause"]) == (run.state.outcome.result.value, run.state.outcome.cause.value)
        else:
            assert job["outcome"] is None


def test_phase_durations_sum_repeated_visits_and_leave_the_last_phase_open():
    assert phase_durations([("A", 0.0), ("B", 2.0), ("A", 3.0), ("C", 7.0)]) == {"A": 6.0, "B": 1.0}
    assert phase_durations([]) == {}


def test_start_state_journals_listen(journal):
    jid = journal.start_job(CMD)
    state, actions = M.start(jid, {}, 5.0)
    journal.record(actions)
    assert journal.job(jid)["transitions"][0]["phase"] == "LISTEN"
