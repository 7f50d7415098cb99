"""The ``[mission]`` config section, owned by :mod:`fetchd.mission` (imports nothing heavy)."""

from __future__ import annotations

from ..config import Field, boolean, integer, number, one_of, string, register_section

SECTION = "mission"
FIELDS: dict[str, Field] = {
}

register_section(SECTION, FIELDS, __name__)
