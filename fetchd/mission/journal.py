"""The job journal: every mission, its phase transitions, recoveries and outcome, in SQLite.

Why SQLite (the standard library's ``sqlite3``): the journal must survive the
daemon being killed at any instant — mid-GRASP included — and say afterwards
which job was running and where it was. Each call is one transaction, so a
``kill -9`` leaves every committed row and none half-written; at start-up
:meth:`Journal.mark_interrupted` turns every job that never finished into an
``interrupted`` one. It is reported, never resumed: a robot that starts
moving on its own after a crash is the failure this guards against.

Durability: WAL mode with ``synchronous=FULL``. With NORMAL, a WAL commit
already survives a killed process, but not a power cut or a kernel crash: the
last commits may roll back. A robot loses power often (a battery runs flat,
an e-stop that cuts power), and the rows written just before that are the
ones that say what it was doing. The journal writes a handful of rows per
phase change, tens per job, so an fsync per commit costs nothing that
matters: measured on the development machine, a transition commits in about
2 ms (median; 6 ms at the 95th percentile) against 0.03 ms with NORMAL. The
runner journals off the control loop's thread. WAL also lets ``fetchctl
jobs`` read while the daemon writes.

Thread-safe: one connection behind a lock (writes are rare and short; the
socket threads and the mission runner share it).

Tables: ``jobs`` (command JSON, created wall time, state = latest phase,
outcome, cause, reason, finished), ``transitions`` (job, phase, ``at`` on the
mission clock, ``elapsed`` since the job's first transition, detail JSON) and
``attempts`` (recoveries and attempts: kind, at, count, detail). Per-phase
durations are the differences between consecutive transitions
(:meth:`Journal.job` computes them).
"""

from __future__ import annotations

import json
import sqlite3
import threading
import time
from pathlib import Path
from typing import Any, Iterable, Mapping

from ..errors import FetchdError
from .actions import PhaseChanged, Recovery
from .outcome import MissionCause, MissionOutcome, Result
from .phases import Phase

#: the journal's file name under ``daemon.state_dir``
FILE_NAME = "journal.sqlite3"
SCHEMA_VERSION = 1
_TERMINAL_STATE = {Result.DONE: Phase.DONE.value, Result.FAILED: Phase.FAILED.value,
                   Result.CANCELLED: Phase.CANCELLED.value}

_SCHEMA = """
CREATE TABLE IF NOT EXISTS jobs (
    id       INTEGER PRIMARY KEY AUTOINCREMENT,
    command  TEXT NOT NULL,
    created  REAL NOT NULL,
    state    TEXT NOT NULL,
    outcome  TEXT,
    cause    TEXT,
    reason   TEXT,
    detail   TEXT,
    finished REAL
);
CREATE TABLE IF NOT EXISTS transitions (
    id      INTEGER PRIMARY KEY AUTOINCREMENT,
    job     INTEGER NOT NULL REFERENCES jobs(id),
    phase   TEXT NOT NULL,
    at      REAL NOT NULL,
    elapsed REAL NOT NULL,
    detail  TEXT
);
CREATE INDEX IF NOT EXISTS transitions_job ON transitions(job, id);
CREATE TABLE IF NOT EXISTS attempts (
    id     INTEGER PRIMARY KEY AUTOINCREMENT,
    job    INTEGER NOT NULL REFERENCES jobs(id),
    kind   TEXT NOT NULL,
    at     REAL NOT NULL,
    count  INTEGER,
    detail TEXT
);
CREATE INDEX IF NOT EXISTS attempts_job ON attempts(job, id);
"""


class JournalError(FetchdError):
    """A journal that cannot be opened, or a call about a job it does not hold or that has ended."""


def default_path(state_dir: str | Path) -> Path:
    """Where the daemon keeps its journal: ``daemon.state_dir``/journal.sqlite3."""
    return Path(state_dir) / FILE_NAME


def _json(value: Any) -> str:
    if value is not None and not isinstance(value, Mapping) and hasattr(value, "to_dict"):
        value = value.to_dict()
    return json.dumps(value, sort_keys=True, default=str)


class Journal:
    """The job journal at ``path`` (created with its directory if missing)."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._db = sqlite3.connect(str(self.path), timeout=5.0, check_same_thread=False,
                                       isolation_level=None)
            mode = self._db.execute("PRAGMA journal_mode=WAL").fetchone()[0]
            if str(mode).lower() != "wal":
                raise JournalError(f"journal {self.path}: the filesystem does not support SQLite's WAL mode "
                                   f"(got {mode!r}); put daemon.state_dir on a local disk")
            self._db.execute("PRAGMA synchronous=FULL")
            self._db.execute("PRAGMA foreign_keys=ON")
            version = self._db.execute("PRAGMA user_version").fetchone()[0]
            if version not in (0, SCHEMA_VERSION):
                raise JournalError(f"journal {self.path} has schema version {version}; this fetchd "
                                   f"reads version {SCHEMA_VERSION}")
            self._db.executescript(_SCHEMA)
            self._db.execute(f"PRAGMA user_version={SCHEMA_VERSION}")
        except sqlite3.Error as exc:
            raise JournalError(f"journal {self.path}: {exc}") from exc
        self._lock = threading.Lock()

    # -- lifecycle ---------------------------------------------------------------------
    def close(self) -> None:
        """Close the connection; idempotent."""
        with self._lock:
            if self._db is not None:
                self._db.close()
                self._db = None

    def __enter__(self) -> "Journal":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _write(self, fn):
        """Run ``fn(connection)`` in one immediate transaction under the lock."""
        with self._lock:
            db = self._conn()
            try:
                db.execute("BEGIN IMMEDIATE")
                try:
                    result = fn(db)
                except BaseException:
                    db.execute("ROLLBACK")
                    raise
                db.execute("COMMIT")
                return result
            except sqlite3.Error as exc:
                raise JournalError(f"journal {self.path}: {exc}") from exc

    def _read(self, fn):
        with self._lock:
            try:
                return fn(self._conn())
            except sqlite3.Error as exc:
                raise JournalError(f"journal {self.path}: {exc}") from exc

    def _conn(self) -> sqlite3.Connection:
        if self._db is None:
            raise JournalError(f"journal {self.path} is closed")
        return self._db

    # -- writes ------------------------------------------------------------------------
    def start_job(self, command: Mapping[str, Any] | Any, created: float | None = None) -> int:
        """A new running job for ``command`` (a mapping, or anything with ``to_dict()``); its id."""
        text = _json(command)
        when = time.time() if created is None else float(created)
        return self._write(lambda db: db.execute(
            "INSERT INTO jobs (command, created, state) VALUES (?, ?, ?)",
            (text, when, Phase.LISTEN.value)).lastrowid)

    def transition(self, job: int, phase: Phase | str, at: float, detail: Mapping[str, Any] | None = None) -> None:
        """Job ``job`` entered ``phase`` at ``at`` (the mission clock)."""
        try:
            name = Phase(phase).value
        except ValueError:
            raise JournalError(f"phase {phase!r}: must be one of {', '.join(p.value for p in Phase)}") from None

        def write(db):
            self._running(db, job, f"record {name}")
            first = db.execute("SELECT at FROM transitions WHERE job = ? ORDER BY id LIMIT 1", (job,)).fetchone()
            elapsed = 0.0 if first is None else float(at) - first[0]
            db.execute("INSERT INTO transitions (job, phase, at, elapsed, detail) VALUES (?, ?, ?, ?, ?)",
                       (job, name, float(at), elapsed, _json(dict(detail or {}))))
            db.execute("UPDATE jobs SET state = ? WHERE id = ?", (name, job))
        self._write(write)

    def attempt(self, job: int, kind: str, at: float, count: int | None = None, detail: str = "") -> None:
        """A recovery or attempt of job ``job`` (``vision_fallback``, ``research``, ``regrasp``...)."""
        def write(db):
            self._running(db, job, f"record a {kind}")
            db.execute("INSERT INTO attempts (job, kind, at, count, detail) VALUES (?, ?, ?, ?, ?)",
                       (job, str(kind), float(at), count, str(detail)))
        self._write(write)

    def finish(self, job: int, outcome: MissionOutcome | Mapping[str, Any], finished: float | None = None) -> None:
        """Job ``job`` ended with ``outcome`` (a :class:`MissionOutcome` or its dict)."""
        if not isinstance(outcome, MissionOutcome):
            outcome = MissionOutcome.from_dict(outcome)
        if outcome.result is Result.INTERRUPTED:
            raise JournalError("a job is marked interrupted only by mark_interrupted, at start-up")
        when = time.time() if finished is None else float(finished)

        def write(db):
            self._running(db, job, "finish it")
            db.execute("UPDATE jobs SET state = ?, outcome = ?, cause = ?, reason = ?, detail = ?, finished = ? "
                       "WHERE id = ?", (_TERMINAL_STATE[outcome.result], outcome.result.value, outcome.cause.value,
                                        outcome.reason, outcome.detail, when, job))
        self._write(write)

    def record(self, actions: Iterable[Any]) -> None:
        """Journal what the machine emitted: every :class:`~.actions.PhaseChanged` (with its
        outcome when terminal) and :class:`~.actions.Recovery`; other actions are not the
        journal's."""
        for action in actions:
            if isinstance(action, PhaseChanged):
                self.transition(action.job, action.phase, action.at, action.detail)
                if action.outcome is not None:
                    self.finish(action.job, action.outcome)
            elif isinstance(action, Recovery):
                self.attempt(action.job, action.kind, action.at, action.count, action.detail)

    def mark_interrupted(self, finished: float | None = None) -> list[int]:
        """At start-up: every job that never finished becomes ``interrupted``; their ids.
        Nothing resumes them."""
        when = time.time() if finished is None else float(finished)

        def write(db):
            rows = db.execute("SELECT id, state FROM jobs WHERE outcome IS NULL ORDER BY id").fetchall()
            for job, state in rows:
                db.execute("UPDATE jobs SET outcome = ?, cause = ?, reason = ?, finished = ? WHERE id = ?",
                           (Result.INTERRUPTED.value, MissionCause.INTERRUPTED.value,
                            f"fetchd stopped during {state} (a crash, a kill or a power cut); "
                            "the job was not resumed", when, job))
            return [job for job, _ in rows]
        return self._write(write)

    @staticmethod
    def _running(db: sqlite3.Connection, job: int, what: str) -> None:
        row = db.execute("SELECT outcome FROM jobs WHERE id = ?", (job,)).fetchone()
        if row is None:
            raise JournalError(f"cannot {what}: the journal has no job {job}")
        if row[0] is not None:
            raise JournalError(f"cannot {what}: job {job} has already ended ({row[0]})")

    # -- reads -------------------------------------------------------------------------
    def jobs(self, limit: int = 20) -> list[dict[str, Any]]:
        """The newest ``limit`` jobs, newest first (without their transitions)."""
        if not isinstance(limit, int) or isinstance(limit, bool) or limit < 1:
            raise JournalError(f"jobs limit {limit!r}: must be a whole number >= 1")
        rows = self._read(lambda db: db.execute(
            "SELECT * FROM jobs ORDER BY id DESC LIMIT ?", (limit,)).fetchall())
        return [self._job_row(r) for r in rows]

    def job(self, job: int) -> dict[str, Any] | None:
        """One job with its transitions, attempts and per-phase durations; None if unknown."""
        def read(db):
            row = db.execute("SELECT * FROM jobs WHERE id = ?", (job,)).fetchone()
            if row is None:
                return None
            steps = db.execute("SELECT phase, at, elapsed, detail FROM transitions WHERE job = ? ORDER BY id",
                               (job,)).fetchall()
            tries = db.execute("SELECT kind, at, count, detail FROM attempts WHERE job = ? ORDER BY id",
                               (job,)).fetchall()
            return row, steps, tries
        found = self._read(read)
        if found is None:
            return None
        row, steps, tries = found
        out = self._job_row(row)
        out["transitions"] = [{"phase": p, "at": at, "elapsed": el, "detail": json.loads(d or "{}")}
                              for p, at, el, d in steps]
        out["attempts"] = [{"kind": k, "at": at, "count": c, "detail": d} for k, at, c, d in tries]
        out["durations"] = phase_durations((p, at) for p, at, _, _ in steps)
        return out

    _COLUMNS = ("id", "command", "created", "state", "outcome", "cause", "reason", "detail", "finished")

    def _job_row(self, row) -> dict[str, Any]:
        d = dict(zip(self._COLUMNS, row))
        d["command"] = json.loads(d["command"])
        return d


def phase_durations(transitions: Iterable[tuple[str, float]]) -> dict[str, float]:
    """Seconds spent in each phase, summed over its visits, from ``(phase, at)`` in order; the
    last phase has no end and no duration (terminal, or where an interrupted job stopped)."""
    out: dict[str, float] = {}
    steps = list(transitions)
    for (phase, at), (_, nxt) in zip(steps, steps[1:]):
        out[phase] = out.get(phase, 0.0) + (nxt - at)
    return out
