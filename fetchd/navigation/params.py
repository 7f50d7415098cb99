"""The ``[navigation]`` config section as a plain mapping.

Every navigation class takes this section (``cfg["navigation"]`` of the loaded
daemon config) rather than individual arguments, so a new key reaches every
piece without threading it through constructors. :func:`navigation_config`
builds a validated section from the built-in defaults plus overrides, which is
what tests and benchmarks use.
"""

from __future__ import annotations

from typing import Any, Mapping

from .. import config as config_mod


def navigation_config(**overrides: Any) -> dict[str, Any]:
    """The validated ``[navigation]`` section: defaults with ``overrides`` applied.

    Raises :class:`~fetchd.errors.ConfigError` naming the key for a bad value, the
    same error the daemon gives for a bad file.
    """
    merged = config_mod.merge(config_mod.defaults(), {"navigation": overrides}, source="navigation")
    return merged["navigation"]


def section(cfg: Mapping[str, Any]) -> Mapping[str, Any]:
    """Accept either a whole daemon config or its ``[navigation]`` section."""
    if "navigation" in cfg and isinstance(cfg["navigation"], Mapping):
        return cfg["navigation"]
    return cfg
