"""The ``[localisation]`` config section, owned by :mod:`fetchd.localisation` (imports nothing heavy)."""

from __future__ import annotations

from ..config import Field, boolean, integer, number, one_of, string, register_section

SECTION = "localisation"
FIELDS: dict[str, Field] = {
}

register_section(SECTION, FIELDS, __name__)
