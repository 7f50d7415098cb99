"""The journal survives a ``kill -9`` of the process writing it, mid-job and mid-write.

A child Python process starts a job, records transitions into GRASP, says so
on stdout, then keeps writing attempts as fast as it can; the test SIGKILLs
it while it writes, reopens the journal in this process, finds the job with
everything the child reported committed, and marks it interrupted.
"""

from __future__ import annotations

import os
import select
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

from fetchd.mission.journal import Journal

CHILD = textwrap.dedent("""
    import sys
    from fetchd.mission.journal import Journal
    j = Journal(sys.argv[1])
    jid = j.start_job({"action": "bring", "object": "banana", "destination": {"kind": "home"}})
    for k, phase in enumerate(("LISTEN", "SEARCH", "PLAN_GRASP", "PRE_GRASP", "GRASP")):
        j.transition(jid, phase, float(k), {"k": k})
    print(jid, flush=True)
    n = 0
    while True:
        n += 1
        j.attempt(jid, "regrasp", 5.0 + n, n, "writing while killed")
        if n % 20 == 0:
            print(n, flush=True)
""")


def _line(proc: subprocess.Popen, timeout: float = 60.0) -> str:
    ready, _, _ = select.select([proc.stdout], [], [], timeout)
    assert ready, "the writer said nothing in time: " + (proc.stderr.read() if proc.poll() is not None else "")
    return proc.stdout.readline().strip()


def test_a_writer_killed_mid_job_leaves_the_job_there_to_mark_interrupted(tmp_path: Path):
    path = tmp_path / "journal.sqlite3"
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    proc = subprocess.Popen([sys.executable, "-c", CHILD, str(path)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)
    try:
        jid = int(_line(proc))
        written = [int(_line(proc)) for _ in range(3)]       # it is writing attempts now
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    with Journal(path) as j:
        assert j._db.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
        job = j.job(jid)
        assert job is not None and job["state"] == "GRASP" and job["outcome"] is None
        assert [t["phase"] for t in job["transitions"]] == ["LISTEN", "SEARCH", "PLAN_GRASP", "PRE_GRASP", "GRASP"]
        counts = [a["count"] for a in job["attempts"]]
        assert counts == list(range(1, len(counts) + 1)) and len(counts) >= written[-1]
        assert j.mark_interrupted() == [jid]
    with Journal(path) as j:              # and the verdict itself is durable
        job = j.job(jid)
        assert job["outcome"] == "interrupted" and "during GRASP" in job["reason"]
