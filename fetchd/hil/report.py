"""A scenario's verdict: named checks that pass or fail, and the figures measured on the way.

Why its own type: ``fetchd hil run`` prints it for people and, with
``--json``, for CI and the benchmark; tests assert on it. A scenario passes
only when every check does, and a check says what was measured against what
it had to meet, so a failed run explains itself.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any


@dataclass(frozen=True)
class Check:
    name: str
    passed: bool
    detail: str

    def to_dict(self) -> dict:
        return {"name": self.name, "passed": self.passed, "detail": self.detail}


@dataclass
class Report:
    """What one scenario run found."""

    scenario: str
    fault: str | None = None
    checks: list[Check] = field(default_factory=list)
    figures: dict[str, Any] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)

    def check(self, name: str, passed: bool, detail: str) -> bool:
        self.checks.append(Check(name, bool(passed), detail))
        return bool(passed)

    @property
    def passed(self) -> bool:
        return bool(self.checks) and all(c.passed for c in self.checks)

    def to_dict(self) -> dict:
        return {"scenario": self.scenario, "fault": self.fault, "passed": self.passed,
                "checks": [c.to_dict() for c in self.checks], "figures": self.figures, "notes": self.notes}

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2, default=_plain)

    def format(self) -> str:
        title = self.scenario + (f" with fault {self.fault}" if self.fault else "")
        lines = [f"{'PASS' if self.passed else 'FAIL'}  {title}"]
        for c in self.checks:
            lines.append(f"  [{'ok' if c.passed else 'FAIL'}] {c.name}: {c.detail}")
        if self.figures:
            lines.append("  figures:")
            for k, v in self.figures.items():
                lines.append(f"    {k}: {_fmt(v)}")
        lines += [f"  note: {n}" for n in self.notes]
        return "\n".join(lines)


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, dict):
        return ", ".join(f"{k}={_fmt(x)}" for k, x in v.items())
    return str(v)


def _plain(v: Any) -> Any:
    return float(v) if hasattr(v, "__float__") else str(v)
