"""The simulator's settings, read from the validated ``[sim]`` config section.

The defaults and the checks live in :data:`fetchd.config.SCHEMA` (the single
source of truth); this dataclass only gives the values names and types, and
:meth:`SimParams.with_overrides` validates ad-hoc overrides the same way a
config file is validated, so a test cannot build a simulator config that the
daemon would refuse.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any, Mapping

from .. import config as fetchd_config


@dataclass(frozen=True)
class SimParams:
    world: str
    seed: int
    realtime: bool
    gui: bool
    physics_hz: float
    camera_rate_hz: float
    camera_width: int
    camera_height: int
    depth_noise_std: float
    misregistration_px: int
    camera_latency_ms: float
    odom_scale_error: float
    odom_heading_drift_deg_per_m: float
    wheel_slip: float
    drop_frame_prob: float
    tag_ids: tuple[int, ...]

    @classmethod
    def from_config(cls, cfg: Mapping[str, Any]) -> "SimParams":
        """From a whole effective config (a missing ``[sim]`` section means the defaults)."""
        section = dict(fetchd_config.defaults()["sim"])
        section.update(cfg.get("sim", {}) if isinstance(cfg, Mapping) else {})
        values = {f.name: section[f.name] for f in fields(cls)}
        values["tag_ids"] = tuple(values["tag_ids"])
        return cls(**values)

    @classmethod
    def with_overrides(cls, **overrides: Any) -> "SimParams":
        """Defaults with ``overrides`` applied, validated like a config file's ``[sim]`` table."""
        if "tag_ids" in overrides:
            overrides["tag_ids"] = list(overrides["tag_ids"])
        cfg = fetchd_config.merge(fetchd_config.defaults(), {"sim": overrides}, source="sim overrides")
        return cls.from_config(cfg)

    @property
    def faults_active(self) -> list[str]:
        """Names of fault knobs set away from their (off) defaults, for logs and status."""
        off = fetchd_config.defaults()["sim"]
        knobs = ("depth_noise_std", "misregistration_px", "camera_latency_ms", "odom_scale_error",
                 "odom_heading_drift_deg_per_m", "wheel_slip", "drop_frame_prob")
        return [k for k in knobs if getattr(self, k) != off[k]]
