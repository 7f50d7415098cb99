"""A small JSGF sentence generator for tests: random sentences a grammar accepts.

Just enough of JSGF for the grammars fetchd writes (rules of alternatives,
``[optional]``, ``(groups)``, ``<rule>`` references); seeded, so a test that
uses it is deterministic.
"""

from __future__ import annotations

import random
import re


def rules(text: str) -> dict[str, str]:
    out = {}
    for line in text.splitlines():
        m = re.match(r"(?:public\s+)?<([^>]+)>\s*=\s*(.*);\s*$", line)
        if m:
            out[m.group(1)] = m.group(2)
    return out


def _tokens(body: str) -> list[str]:
    return re.findall(r"<[^>]+>|[\[\]()|]|[^\s\[\]()|<>]+", body)


def sentence(text: str, rng: random.Random, start: str = "command") -> str:
    table = rules(text)

    def expand(toks: list[str]) -> list[str]:
        # split top-level alternatives
        alts, depth, cur = [], 0, []
        for t in toks:
            if t in "([":
                depth += 1
            elif t in ")]":
                depth -= 1
            if t == "|" and depth == 0:
                alts.append(cur)
                cur = []
            else:
                cur.append(t)
        alts.append(cur)
        seq = rng.choice(alts)
        out, i = [], 0
        while i < len(seq):
            t = seq[i]
            if t in "([":
                close = ")" if t == "(" else "]"
                depth, j = 1, i + 1
                while depth:
                    depth += seq[j] in "([" and 1 or 0
                    depth -= seq[j] in ")]" and 1 or 0
                    j += 1
                inner = seq[i + 1:j - 1]
                if close == ")" or rng.random() < 0.5:
                    out += expand(inner)
                i = j
            elif t.startswith("<"):
                out += expand(_tokens(table[t[1:-1]]))
                i += 1
            else:
                out.append(t)
                i += 1
        return out

    return " ".join(expand(_tokens(table[start])))
