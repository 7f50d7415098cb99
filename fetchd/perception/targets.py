"""Checking a target named in a command against what perception can see.

A command such as "bring me the bananas" must be refused when it is given, not
after minutes of fruitless exploring, and the refusal should say which names
would work. Names are compared after folding case, separators (``_``, ``-``,
runs of spaces) and a plain English plural, because they arrive from speech
recognition and hand-typed ``fetchctl`` commands, not from the model file.
"""

from __future__ import annotations

import re
from typing import Iterable

from ..errors import FetchdError
from .errors import UnknownTargetError


class UnavailableTargetError(FetchdError):
    """A person or tag bin named while the perception that finds it is off, or unknown to it."""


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


def resolve_target(text: str, object_names: Iterable[str], *, tags=None, faces=None) -> str:
    """The canonical navigation target for ``text``: a class name, ``tag:N`` or ``person:NAME``.

    ``tags`` (a :class:`~.tags.TagDetector`) and ``faces`` (a
    :class:`~.faces.FaceRecogniser`) are None when that perception is off; a
    target that needs it is then refused with the reason, as is a tag id its
    family cannot hold or a person nobody enrolled — before anything moves.
    """
    raw = str(text).strip()
    if raw.lower().startswith("person:"):
        who = normalise_name(raw.split(":", 1)[1])
        if faces is None:
            raise UnavailableTargetError(
                f"cannot look for {raw!r}: face recognition is off (install the faces extra and "
                "enrol people with `fetchctl faces add NAME PHOTO`)")
        known = {normalise_name(n): n for n in faces.known.names}
        if who not in known:
            listed = ", ".join(sorted(set(known.values()))) or "nobody yet"
            raise UnavailableTargetError(
                f"cannot look for {raw!r}: no one of that name is enrolled; known people: {listed} "
                "(add one with `fetchctl faces add NAME PHOTO`)")
        return f"person:{known[who]}"
    if raw.lower().startswith("tag"):
        if tags is None:
            raise UnavailableTargetError(
                f"cannot look for {raw!r}: AprilTag detection is off (install the tags extra)")
        return f"tag:{tags.destinations.resolve(raw)}"
    return validate_target(raw, object_names)
