"""The per-job report: a short JSON summary and the job's pictures, in the state directory.

A fetch that failed is understood from its pictures (the map where the search
ended, the grasp plan that was refused) and its phases' durations; the journal
holds the rows, the report puts what a person looks at in one folder:
``<state_dir>/jobs/<id>/summary.json`` beside copies of the pictures.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path
from typing import Any, Iterable, Mapping


def write_report(state_dir: str | Path, job: Mapping[str, Any] | None, pictures: Iterable[str],
                 person_searches: Iterable[Mapping[str, Any]] = ()) -> Path:
    """Write the job's report (``job`` as :meth:`~.journal.Journal.job` returns it); its folder.
    ``person_searches`` (:meth:`~.person_search.PersonSearch.to_dict`) say where a search for a
    person looked and why each look ended: what a failed delivery to a person is understood by."""
    if job is None:
        raise ValueError("no such job in the journal")
    folder = Path(state_dir) / "jobs" / str(job["id"])
    folder.mkdir(parents=True, exist_ok=True)
    copied = []
    for pic in dict.fromkeys(pictures):        # each once, in order
        src = Path(pic)
        if src.is_file():
            dst = folder / src.name
            shutil.copyfile(src, dst)
            copied.append(dst.name)
    summary = {
        "job": job["id"], "command": job["command"], "state": job["state"], "outcome": job.get("outcome"),
        "cause": job.get("cause"), "reason": job.get("reason"), "created": job.get("created"),
        "finished": job.get("finished"), "durations": job.get("durations", {}),
        "phases": [t["phase"] for t in job.get("transitions", [])],
        "recoveries": [{"kind": a["kind"], "count": a["count"], "detail": a["detail"]}
                       for a in job.get("attempts", [])],
        "pictures": copied,
    }
    searches = list(person_searches)
    if searches:
        summary["person_searches"] = searches
    tmp = folder / ".summary.json.tmp"
    tmp.write_text(json.dumps(summary, indent=2, default=str) + "\n")
    os.replace(tmp, folder / "summary.json")
    return folder
