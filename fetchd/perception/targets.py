"""Checking an object name from a command against what the detector can see.

A command such as "bring me the bananas" must be refused when it is given, not
after minutes of fruitless exploring, and the refusal should say which names
would work. Names are compared after folding case, separators (``_``, ``-``,
runs of spaces) and a plain English plural, because they arrive from speech
recognition and hand-typed ``fetchctl`` commands, not from the model file.
"""

from __future__ import annotations

import re
from typing import Iterable

from .errors import UnknownTargetError


def normalise_name(name: str) -> str:
    """Lower case, ``_``/``-`` as spaces, single spaces, no surrounding blanks."""
    return re.sub(r"\s+", " ", re.sub(r"[_\-]+", " ", str(name))).strip().lower()


def validate_target(name: str, names: Iterable[str]) -> str:
    """Return the model's own spelling of ``name``, or raise :class:`UnknownTargetError`.

    Tries the exact (normalised) name, then the name without a trailing ``s`` or
    ``es`` ("bananas", "buses"), so a spoken plural still finds its class.
    """
    names = tuple(names)
    by_norm = {normalise_name(n): n for n in names}
    key = normalise_name(name)
    if key:
        candidates = [key]
        if key.endswith("es"):
            candidates.append(key[:-2])
        if key.endswith("s"):
            candidates.append(key[:-1])
        for c in candidates:
            if c in by_norm:
                return by_norm[c]
    raise UnknownTargetError(str(name), names)
