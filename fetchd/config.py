"""Configuration: built-in defaults, a TOML file on top, validated on load.

The schema is the single source of truth for every key: its type, its default,
what values are allowed and a one-line doc. ``fetchd check-config`` prints the
effective config from it and ``etc/fetchd.toml`` documents the same keys. An
error always names the key, the bad value and what is allowed, because a robot
that starts on a typo'd config is worse than one that refuses to start.
"""

from __future__ import annotations

import copy
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping

from .errors import ConfigError
from .targets import tag_reference

LOG_LEVELS = ("debug", "info", "warning", "error")
#: socket roles, least to most privileged (fetchd.daemon.peercred)
ROLES = ("observe", "operate", "admin")


@dataclass(frozen=True)
class Field:
    """One config key: default, a checker returning an error text or None, and a doc line."""

    default: Any
    check: Callable[[Any], str | None]
    doc: str


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def number(lo: float | None = None, hi: float | None = None, *, lo_open: bool = False):
    def check(v: Any) -> str | None:
        desc = "a finite number"
        if lo is not None and hi is not None:
            desc += f" in {'(' if lo_open else '['}{lo}, {hi}]"
        elif lo is not None:
            desc += f" {'>' if lo_open else '>='} {lo}"
        if not _is_number(v):
            return f"must be {desc}"
        if lo is not None and (v < lo or (lo_open and v == lo)):
            return f"must be {desc}"
        if hi is not None and v > hi:
            return f"must be {desc}"
        return None
    return check


def integer(lo: int | None = None, hi: int | None = None):
    def check(v: Any) -> str | None:
        rng = f" in [{lo}, {hi}]" if lo is not None and hi is not None else (
            f" >= {lo}" if lo is not None else "")
        if not isinstance(v, int) or isinstance(v, bool):
            return f"must be an integer{rng}"
        if (lo is not None and v < lo) or (hi is not None and v > hi):
            return f"must be an integer{rng}"
        return None
    return check


def boolean(v: Any) -> str | None:
    return None if isinstance(v, bool) else "must be true or false"


def one_of(*allowed: str):
    def check(v: Any) -> str | None:
        if v not in allowed:
            return f"must be one of: {', '.join(repr(a) for a in allowed)}"
        return None
    return check


def auto_or(check_value: Callable[[Any], str | None]):
    """The string 'auto' (the code chooses, e.g. from the image size), or a value ``check_value`` takes."""
    def check(v: Any) -> str | None:
        if v == "auto":
            return None
        problem = check_value(v)
        return None if problem is None else f"{problem}, or 'auto'"
    return check


def string(allow_empty: bool = True):
    def check(v: Any) -> str | None:
        if not isinstance(v, str):
            return "must be a string"
        if not allow_empty and not v:
            return "must be a non-empty string"
        return None
    return check


def int_list(lo: int = 0):
    def check(v: Any) -> str | None:
        if not isinstance(v, list) or not all(isinstance(i, int) and not isinstance(i, bool)
                                               and i >= lo for i in v):
            return f"must be a list of integers >= {lo}"
        return None
    return check


def abs_path(v: Any) -> str | None:
    if not isinstance(v, str) or not v.startswith("/"):
        return "must be an absolute path string"
    if len(v.encode()) > 107:
        return "must be at most 107 bytes (the AF_UNIX path limit)"
    return None


TAG_FAMILIES = ("tag36h11", "tag25h9", "tag16h5", "tagCircle21h7", "tagCircle49h12",
                "tagStandard41h12", "tagStandard52h13", "tagCustom48h12")


def tag_destinations(v: Any) -> str | None:
    """A list of ``{id = N, name = "..."}`` tables: unique ids, unique names (case-folded)."""
    shape = 'must be a list of tables like {id = 2, name = "banana bin"}'
    if not isinstance(v, list):
        return shape
    ids: set[int] = set()
    names: set[str] = set()
    for i, item in enumerate(v):
        if not isinstance(item, Mapping) or set(item) != {"id", "name"}:
            return f"{shape}; item {i} is {item!r} (exactly the keys id and name)"
        tag, name = item["id"], item["name"]
        if not isinstance(tag, int) or isinstance(tag, bool) or tag < 0:
            return f"{shape}; item {i}: id must be an integer >= 0, got {tag!r}"
        if not isinstance(name, str) or not name.strip():
            return f"{shape}; item {i}: name must be a non-empty string, got {name!r}"
        if tag_reference(name) is not None:
            return f"{shape}; item {i}: name {name!r} reads as a tag id (which always means that tag)"
        key = " ".join(name.lower().split())
        if tag in ids:
            return f"{shape}; tag id {tag} is listed twice"
        if key in names:
            return f"{shape}; destination name {name!r} is listed twice"
        ids.add(tag)
        names.add(key)
    return None


def abs_path_or_empty(v: Any) -> str | None:
    if v == "":
        return None
    return abs_path(v)


def description_file(v: Any) -> str | None:
    """Empty (the built-in robot) or an absolute path to a description file that loads."""
    if v == "":
        return None
    if not isinstance(v, str) or not v.startswith("/"):
        return "must be empty (the built-in robot) or an absolute path to a .toml or .json file"
    from .description.loader import problem   # lazily: the description imports numpy types
    return problem(v)


#: keys that no longer exist, with what replaced them (an unknown-key error alone would not say)
RETIRED = {
    ("navigation", "robot_radius"): "the clearance radius is now the robot description's footprint radius "
                                    "plus navigation.footprint_margin (0.175 m + 0.025 m = 0.2 m by default): "
                                    "set footprint_margin to R - 0.175 for robot_radius = R, or change "
                                    "base.footprint_radius in the file robot.description names",
}


def abs_dir(v: Any) -> str | None:
    if not isinstance(v, str) or not v.startswith("/"):
        return "must be an absolute path string"
    return None


SCHEMA: dict[str, dict[str, Field]] = {
    "daemon": {
        "socket": Field("/run/fetchd/fetchd.sock", abs_path,
                        "Unix socket the JSON-RPC API listens on (mode 0660)"),
        "estop_socket": Field("", abs_path_or_empty,
                              "second socket that serves only `estop`, on its own thread, so a flooded API "
                              "socket cannot lock the e-stop out (empty: daemon.socket with .sock replaced "
                              "by .estop.sock)"),
        "allow_uids": Field([], int_list(), "peer uids allowed on the socket with daemon.default_role "
                            "(besides the socket group)"),
        "allow_gids": Field([], int_list(), "peer gids allowed on the socket with daemon.default_role; the "
                            "socket's own group is always allowed"),
        "default_role": Field("operate", one_of(*ROLES), "role of a peer allowed by allow_uids, allow_gids "
                              "or the socket's group and listed in no role list below"),
        "observe_uids": Field([], int_list(), "peer uids with role 'observe' (status, events, map)"),
        "observe_gids": Field([], int_list(), "peer gids with role 'observe'"),
        "operate_uids": Field([], int_list(), "peer uids with role 'operate' (observe, plus motion and jobs)"),
        "operate_gids": Field([], int_list(), "peer gids with role 'operate'"),
        "admin_uids": Field([0], int_list(), "peer uids with role 'admin' (operate, plus reset_estop, faces "
                            "and driver methods); the daemon's own uid is always admin"),
        "admin_gids": Field([], int_list(), "peer gids with role 'admin'"),
        "log_level": Field("info", one_of(*LOG_LEVELS), "log verbosity"),
        "state_dir": Field("/var/lib/fetchd", abs_dir, "where fetchd keeps what it makes (map pictures under maps/)"),
        "event_interval": Field(1.0, number(0.05, 60.0), "seconds between loop statistics events"),
        "max_clients": Field(64, integer(1, 1024), "simultaneous socket clients; more are refused "
                             "(a connection over the limit may still send one `estop`)"),
        "max_clients_per_process": Field(16, integer(1, 1024), "simultaneous socket clients from one "
                                         "process (peer pid); more are refused like max_clients"),
        "idle_timeout": Field(60.0, number(0.0, 86400.0), "seconds a connection that is not subscribed "
                              "to events may send nothing before it is closed (0: never)"),
    },
    "drivers": {
        "default": Field("fake", string(False), "driver for every device unless overridden below"),
        "camera": Field("", string(), "driver for the camera (empty: use default)"),
        "base": Field("", string(), "driver for the base (empty: use default)"),
        "head": Field("", string(), "driver for the pan/tilt head (empty: use default)"),
        "arm": Field("", string(), "driver for the arm and gripper (empty: use default)"),
    },
    "robot": {
        "description": Field("", description_file, "the robot's geometry (footprint, wheels, head chain and "
                             "camera mount, arm chain, gripper): empty for the built-in LoCoBot-class robot, or "
                             "an absolute path to a .toml or .json file overriding parts of it"),
    },
    "control": {
        "rate_hz": Field(50.0, number(1.0, 1000.0), "control loop rate"),
        "command_timeout": Field(0.5, number(0.02, 10.0), "seconds a motion command lasts unless renewed"),
        "joint_command_timeout": Field(5.0, number(0.05, 60.0), "seconds a head/arm/gripper position command may take unless renewed"),
        "stall_timeout": Field(0.2, number(0.02, 5.0), "stall watchdog: stop everything if the loop has not ticked for this long"),
        "health_rate_hz": Field(10.0, number(0.1, 100.0), "how often the loop polls device health"),
        "stale_camera": Field(0.5, number(0.05, 10.0), "a camera whose newest frame is older than this (s) is a fault "
                              "that stops motion (keep it above two frame periods)"),
        "stale_base": Field(0.25, number(0.05, 10.0), "a base whose newest odometry is older than this (s) is a fault "
                            "that stops motion"),
        "stale_head": Field(0.25, number(0.05, 10.0), "a head whose newest joint state is older than this (s) is a "
                            "fault that stops motion"),
        "stale_arm": Field(0.25, number(0.05, 10.0), "an arm whose newest joint state or gripper reading is older "
                           "than this (s) is a fault that stops motion"),
        "reset_probe_time": Field(0.3, number(0.05, 2.0), "reset_estop after a stall: seconds the control loop "
                                  "moves each stalled device to see whether it moves again"),
        "reset_probe_angular": Field(0.2, number(0.01, 1.0), "stall probe of the base: rotate in place at this "
                                     "rate (rad/s, at most limits.max_angular)"),
        "reset_probe_joint": Field(0.03, number(0.005, 0.2), "stall probe of the head and arm: move each joint "
                                   "this far (rad) within its limits and back"),
        "reset_probe_gripper": Field(0.005, number(0.001, 0.02), "stall probe of the gripper: change the "
                                     "aperture this much (m) and back"),
        "realtime_priority": Field(10, integer(0, 99), "SCHED_FIFO priority of the loop thread (0: ordinary scheduling)"),
        "switch_interval_ms": Field(0.5, number(0.05, 10.0), "Python GIL switch interval; lower keeps the loop on time beside busy threads"),
    },
    "limits": {
        "max_linear": Field(0.5, number(0.0, 5.0, lo_open=True), "base linear speed limit, m/s"),
        "max_angular": Field(1.5, number(0.0, 10.0, lo_open=True), "base angular speed limit, rad/s"),
        "max_linear_accel": Field(1.0, number(0.0, 20.0, lo_open=True), "base linear acceleration limit, m/s^2"),
        "max_angular_accel": Field(3.0, number(0.0, 50.0, lo_open=True), "base angular acceleration limit, rad/s^2"),
    },
    "perception": {
        "detector": Field("yolo", one_of("yolo", "sim_groundtruth"),
                          "object detector backend: 'yolo' runs perception.model; 'sim_groundtruth' "
                          "takes boxes from the simulator (sim only; stated in the logs and status)"),
        "model": Field("", string(), "YOLOv8 detection .onnx file (empty: none; get one with "
                       "`fetchd model export --weights yolov8n.pt`)"),
        "conf_threshold": Field(0.25, number(0.0, 1.0), "minimum detection confidence"),
        "iou_threshold": Field(0.45, number(0.0, 1.0), "per-class NMS IoU above which the weaker box is dropped"),
        "threads": Field(2, integer(0, 64), "onnxruntime intra-op threads (0: one per core)"),
        "imgsz": Field(640, integer(32, 4096), "network input size, px, for a model whose input is dynamic "
                       "(a fixed-size model uses its own)"),
        "max_detections": Field(300, integer(1, 10000), "most detections kept per frame"),
        "rate_hz": Field(5.0, number(0.1, 60.0), "perception worker rate (frames detected per second, at most)"),
        "confirm_frames": Field(2, integer(1, 100), "frames a target must be detected in to count as confirmed (within perception.confirm_window)"),
        "confirm_window": Field(2.0, number(0.0, 60.0, lo_open=True), "seconds within which perception.confirm_frames detections confirm a target"),
        "refute_misses": Field(5, integer(1, 1000), "detection frames running that show a confirmed object's spot in plain view (inside the image, "
                               "0.35-2.2 m away, not hidden) with nothing detected there before the estimate is withdrawn"),
    },
    "tags": {
        "family": Field("tag36h11", one_of(*TAG_FAMILIES), "AprilTag family (pupil-apriltags) of the bin markers"),
        "size_m": Field(0.173, number(0.005, 2.0), "side of a tag's black square, metres (sets the pose's scale; "
                        "the simulator's bins carry 0.173 m tags)"),
        "destinations": Field([], tag_destinations, "tag ids as named destinations, e.g. "
                              "[{id = 2, name = \"banana bin\"}]; a command may name the bin or say 'tag:2'"),
        "decimate": Field("auto", auto_or(number(1.0, 8.0)), "quad decimation: find tags in an image this many "
                          "times smaller, then refine corners at full resolution; 'auto' decimates each image to about "
                          "320 px wide (1 at 320x240, 2 at 640x480), so a low-resolution camera keeps its range; at "
                          "640x480 2 takes ~11 ms and reads 0.173 m tags to ~6 m, 1 takes ~45 ms and reaches ~8 m"),
        "threads": Field(1, integer(1, 16), "threads the tag detector uses"),
    },
    "faces": {
        "dir": Field("/var/lib/fetchd/faces", abs_dir, "face-set directory: one folder per person holding their "
                     "photos (`fetchctl faces add NAME IMAGE`); encodings are cached beside them"),
        "tolerance": Field(0.6, number(0.0, 1.0, lo_open=True), "largest face-encoding distance that still "
                           "counts as a match (lower is stricter; confidence is 1 - distance)"),
        "rate_hz": Field(10.0, number(0.1, 10.0), "most face-recognition passes per second"),
        "model": Field("hog", one_of("hog", "cnn"), "face locator: 'hog' (CPU, fast) or 'cnn' (dlib's CNN; slow without a GPU)"),
        "upsample": Field(1, integer(0, 3), "times the image is upsampled to find faces (1 finds faces "
                          "down to about 40 px; each step costs about 4x)"),
        "jitters": Field(1, integer(1, 100), "re-samplings per encoding (more: slightly more accurate, linearly slower)"),
        "sim_enrol": Field(True, boolean, "in a simulated world, enrol its people's faces in a sim face set "
                           "(daemon.state_dir/sim-faces) recognised beside faces.dir"),
        "reuse_s": Field(1.0, number(0.0, 10.0), "a face that stays where it was recognised keeps its name this "
                         "long before it is encoded again (0: encode every face in every frame)"),
    },
    "navigation": {
        "mode": Field("mapped", one_of("mapped", "vision"),
                      "'mapped': occupancy grid, frontiers, A* and path following; 'vision': rotate, "
                      "centre the target and drive to it (no map, slow, reactive stop only)"),
        "vision_fallback": Field(False, boolean, "a mapped-mode approach that fails not_found, unreachable or lost_target goes on in vision mode"),
        "grid_size": Field(300, integer(20, 4000), "occupancy grid side at start, cells (the grid is centred on the start pose)"),
        "grid_max_size": Field(1000, integer(20, 4000), "the grid grows past an edge the rays reach, up to this many cells a side"),
        "grid_grow_step": Field(100, integer(1, 4000), "cells added to a side each time the grid grows"),
        "resolution": Field(0.05, number(0.005, 1.0), "occupancy grid cell size, m"),
        "obstacle_min_z": Field(0.10, number(-1.0, 5.0), "depth hits below this height (m above the floor) are floor, not obstacles"),
        "obstacle_max_z": Field(0.80, number(0.0, 5.0), "depth hits above this height are ceiling or table undersides, not obstacles"),
        "ray_min": Field(0.4, number(0.0, 20.0), "depth returns nearer than this (m from the camera) are ignored"),
        "ray_max": Field(5.0, number(0.1, 50.0), "depth rays are used up to this range (m); beyond it they only clear space"),
        "rays_per_frame": Field(4800, integer(1, 1_000_000), "rays cast per depth frame, on equally spaced image columns and rows"),
        "log_odds_hit": Field(0.85, number(0.0, 10.0, lo_open=True), "log-odds added to a cell hit in a frame"),
        "log_odds_miss": Field(-0.4, number(-10.0, 0.0), "log-odds added to a cell a ray passed through in a frame (and not hit)"),
        "log_odds_limit": Field(4.0, number(0.1, 50.0), "cell log-odds are clamped to [-limit, limit] so the map can change its mind"),
        "occupied_log_odds": Field(0.6, number(0.0, 50.0), "a cell with log-odds at or above this is occupied"),
        "free_log_odds": Field(-0.35, number(-50.0, 0.0), "a cell with log-odds at or below this is free"),
        "min_viewpoint_angle_deg": Field(20.0, number(0.0, 180.0), "a hit certifies a cell when its bearing from the cell differs this much from the first hit's"),
        "min_viewpoint_baseline": Field(0.5, number(0.0, 100.0), "... or when its camera stood at least this far (m) from the first hit's camera"),
        "min_frontier_cells": Field(8, integer(1, 100000), "frontier clusters smaller than this are discarded"),
        "frontier_min_robot_dist": Field(1.0, number(0.0, 100.0), "frontier clusters whose goal is nearer the robot than this (m) are discarded"),
        "frontier_obstacle_clearance": Field(0.35, number(0.0, 10.0), "frontier clusters whose goal is nearer an obstacle than this (m) are discarded"),
        "frontier_unknown_radius": Field(1.0, number(0.05, 20.0), "radius (m) around a frontier goal over which unknown area is counted for its score"),
        "frontier_timeout": Field(30.0, number(0.1, 3600.0), "seconds a frontier may go without progress before it is blacklisted"),
        "frontier_progress": Field(0.25, number(0.0, 100.0), "metres nearer a frontier the robot must get to count as progress"),
        "frontier_blacklist_radius": Field(0.5, number(0.0, 100.0), "frontier goals within this distance (m) of a blacklisted one are blacklisted too"),
        "sighting_radius": Field(1.5, number(0.0, 100.0), "frontiers within this distance (m) of the last target sighting are preferred"),
        "sighting_bonus": Field(10.0, number(1.0, 1e6), "score multiplier of frontiers near the last target sighting"),
        "astar_max_expansions": Field(50000, integer(1, 100_000_000), "A* gives up after expanding this many cells"),
        "footprint_margin": Field(0.025, number(0.0, 5.0), "obstacles are inflated by the robot's clearance radius before planning: the description's footprint radius plus this margin (m)"),
        "path_clearance": Field(0.05, number(0.0, 1.0), "extra clearance (m) planned paths keep beyond the clearance radius, so the reactive corridor does not graze what a path passes"),
        "waypoint_spacing": Field(1.0, number(0.05, 100.0), "planned paths are simplified to about one waypoint per this many metres"),
        "waypoint_tolerance": Field(0.15, number(0.01, 10.0), "a waypoint counts as reached within this distance (m)"),
        "heading_gain": Field(1.5, number(0.0, 100.0, lo_open=True), "proportional gain from heading error (rad) to angular speed (rad/s)"),
        "rotate_in_place_deg": Field(45.0, number(0.0, 180.0), "heading errors above this turn in place before driving on"),
        "cruise_speed": Field(0.3, number(0.0, 5.0, lo_open=True), "path-following linear speed, m/s"),
        "max_turn_rate": Field(1.0, number(0.0, 10.0, lo_open=True), "navigation angular speed limit, rad/s"),
        "command_duration": Field(0.3, number(0.02, 10.0), "duration (s) of each navigation drive command; renewed every update"),
        "reactive_stop_dist": Field(0.3, number(0.0, 10.0), "stop and replan when an obstacle in the forward corridor is nearer than this (m)"),
        "reactive_corridor_margin": Field(0.02, number(0.0, 5.0), "the forward corridor is the robot's width plus this margin each side (m)"),
        "stall_time": Field(4.0, number(0.0, 600.0), "mapped mode: driving commanded this long (s) while the pose moves less than "
                            "stall_distance and turns less than stall_angle_deg is a stall (wedged on a door frame or a "
                            "chair leg the reactive check does not see): back up and replan (0: off)"),
        "stall_distance": Field(0.05, number(0.0, 10.0), "... moving less than this (m) in stall_time"),
        "stall_angle_deg": Field(5.0, number(0.0, 360.0), "... and turning less than this (degrees)"),
        "standoff": Field(0.35, number(0.0, 10.0), "approach stops when the target is within this distance (m)"),
        "person_standoff": Field(0.8, number(0.0, 10.0), "approaching a person (found by face) stops within this distance (m): a hand-over distance"),
        "tag_search_range": Field(2.5, number(0.5, 20.0), "a search for a tag bin counts floor as searched only once the camera has seen it from within this distance (m): a 0.17 m tag is about 18 px across at 2.7 m on a 320-px camera"),
        "standoff_margin": Field(0.03, number(0.0, 1.0), "the approach aims this much inside the standoff (m), so estimation error still ends within it"),
        "closing_gap": Field(0.035, number(0.0, 1.0), "closing in on a target (the approach's last creep, a grasp's base moves) stops this far (m) short of where the round body (footprint plus footprint_margin) would touch what is ahead, such as the edge of the table the object is on: room for the stowed arm to unfold"),
        "drift_stop_px": Field(60, integer(0, 10000), "approach: target this far (px) off the image centre stops the robot to re-centre"),
        "drift_resume_px": Field(40, integer(0, 10000), "approach: re-centring ends (and a replan follows) within this many px"),
        "align_turn_rate": Field(0.4, number(0.0, 10.0, lo_open=True), "top turn rate (rad/s) while re-centring a drifting target (proportional below it)"),
        "target_lost_timeout": Field(3.0, number(0.0, 600.0), "approach and vision mode: seconds without a sighting before the target counts as lost"),
        "vision_speed": Field(0.12, number(0.0, 5.0, lo_open=True), "vision mode: forward speed (m/s); slow, since it has no map"),
        "vision_scan_rate": Field(0.8, number(0.0, 10.0, lo_open=True), "vision mode: turn rate (rad/s) while scanning for the target (the mapped scans turn at 0.8)"),
        "vision_slow_dist": Field(1.0, number(0.0, 100.0), "vision mode: speed ramps down linearly inside this distance (m) of the standoff"),
        "vision_roam_legs": Field(4, integer(0, 100), "vision mode: the search ends not_found when this many roaming legs in a row would find nothing unseen to look at (0: fail after the first full turn)"),
        "vision_roam_dist": Field(2.0, number(0.1, 50.0), "vision mode: length of one roaming leg (m)"),
        "vision_blocked_timeout": Field(5.0, number(0.0, 600.0), "vision mode: seconds stopped by the reactive check, after its detours (at most 8), before giving up"),
    },
}


#: modules holding the built-in packages' own sections (``SECTION`` name and ``FIELDS``): the
#: manipulation job's, then the built-in drivers'
BUILTIN_SECTIONS = ("fetchd.localisation.schema", "fetchd.manipulation.schema", "fetchd.speech.schema",
                    "fetchd.mission.schema", "fetchd.drivers.fake.schema", "fetchd.sim_driver.schema",
                    "fetchd.drivers.realsense.schema", "fetchd.drivers.can.schema",
                    "fetchd.drivers.dynamixel.schema")
#: entry-point group through which a plug-in driver brings its section: the entry point
#: names a module (or object) with ``SECTION`` and ``FIELDS`` like the built-in ones
SECTION_ENTRY_POINTS = "fetchd.config_sections"


def register_section(name: str, fields: Mapping[str, Field], owner: str = "") -> None:
    """Add a driver's config section to :data:`SCHEMA` (validated, documented, generated).

    A name that is already taken is an error naming both owners, so two plug-ins
    cannot silently share (or shadow) a section.
    """
    if name in SCHEMA and _OWNERS.get(name) == (owner or name):
        return   # the same module registering again (an import cycle's second pass): a no-op
    if name in SCHEMA:
        raise ConfigError(f"config section [{name}] of {owner or 'a driver'} is already defined"
                          f"{' by ' + _OWNERS[name] if name in _OWNERS else ''}")
    if not all(isinstance(f, Field) for f in fields.values()):
        raise ConfigError(f"config section [{name}] of {owner or 'a driver'}: every value must be a "
                          "fetchd.config.Field")
    SCHEMA[name] = dict(fields)
    _OWNERS[name] = owner or name
    # one order whatever was imported first (docs and etc/fetchd.toml are generated from it):
    # the core sections, then the built-in drivers' in BUILTIN_SECTIONS order, then plug-ins'
    rank = {m: i for i, m in enumerate(BUILTIN_SECTIONS)}
    ordered = sorted(SCHEMA.items(), key=lambda kv: (
        kv[0] in _OWNERS, rank.get(_OWNERS.get(kv[0]), len(rank)), kv[0] if kv[0] in _OWNERS else ""))
    SCHEMA.clear()
    SCHEMA.update(ordered)


_OWNERS: dict[str, str] = {}


def _register_driver_sections() -> None:
    """The built-in drivers' sections, then any plug-in's (entry points), once at import.

    Each built-in schema module registers itself at its end, so this works whichever is
    imported first: from here (the module runs to its end), or the driver first (then the
    module is half-built when this runs, and registers itself once it is complete).
    """
    import importlib
    from importlib import metadata
    for module in BUILTIN_SECTIONS:
        importlib.import_module(module)
    for ep in metadata.entry_points(group=SECTION_ENTRY_POINTS):
        try:
            obj = ep.load()
            register_section(obj.SECTION, obj.FIELDS, f"plug-in {ep.name} ({ep.value})")
        except Exception as exc:   # a broken plug-in must not stop fetchd from reading its config
            import logging
            logging.getLogger(__name__).warning("config section plug-in %s failed to load: %s",
                                                ep.name, exc)


def defaults() -> dict[str, dict[str, Any]]:
    """The built-in config: what ``fetchd run`` uses with no file."""
    return {sec: {k: copy.deepcopy(f.default) for k, f in fields.items()}
            for sec, fields in SCHEMA.items()}


def merge(base: Mapping[str, Any], overlay: Mapping[str, Any], source: str = "config") -> dict:
    """Validate ``overlay`` against the schema and return ``base`` updated by it."""
    out = copy.deepcopy(dict(base))
    if not isinstance(overlay, Mapping):
        raise ConfigError(f"{source}: the top level must be a table of sections")
    for sec, table in overlay.items():
        if sec not in SCHEMA:
            raise ConfigError(f"{source}: unknown section [{sec}]; allowed sections: "
                              f"{', '.join('[' + s + ']' for s in SCHEMA)}")
        if not isinstance(table, Mapping):
            raise ConfigError(f"{source}: '{sec}' must be a table ([{sec}]), got {table!r}")
        for key, value in table.items():
            fields = SCHEMA[sec]
            if (sec, key) in RETIRED:
                raise ConfigError(f"{source}: {sec}.{key} is no longer a setting: {RETIRED[sec, key]}")
            if key not in fields:
                raise ConfigError(f"{source}: unknown key '{sec}.{key}'; allowed keys in [{sec}]: "
                                  f"{', '.join(fields)}")
            problem = fields[key].check(value)
            if problem:
                raise ConfigError(f"{source}: {sec}.{key} = {value!r}: {problem}")
            out[sec][key] = copy.deepcopy(value)
    _check_cross(out, source)
    return out


def _check_cross(cfg: Mapping[str, Any], source: str) -> None:
    """Rules that involve more than one key."""
    nav = cfg["navigation"]
    for lo, hi in (("obstacle_min_z", "obstacle_max_z"), ("ray_min", "ray_max"),
                   ("drift_resume_px", "drift_stop_px"), ("free_log_odds", "occupied_log_odds")):
        if not nav[lo] < nav[hi]:
            raise ConfigError(f"{source}: navigation.{lo} = {nav[lo]!r} must be below "
                              f"navigation.{hi} = {nav[hi]!r}")
    period = 1.0 / cfg["control"]["rate_hz"]
    if cfg["control"]["stall_timeout"] < 2 * period:
        raise ConfigError(
            f"{source}: control.stall_timeout = {cfg['control']['stall_timeout']!r}: must be at least "
            f"two loop periods ({2 * period:.3f} s at control.rate_hz = {cfg['control']['rate_hz']})")
    if cfg["control"]["command_timeout"] < period:
        raise ConfigError(
            f"{source}: control.command_timeout = {cfg['control']['command_timeout']!r}: must be at "
            f"least one loop period ({period:.3f} s)")


def parse_override(text: str) -> dict[str, dict[str, Any]]:
    """``"sim.camera_width=160"`` -> ``{"sim": {"camera_width": 160}}``: one ``--set`` on a command
    line, the value in TOML syntax (a bare word is a string); ValueError says the form."""
    key, sep, raw = text.partition("=")
    section, dot, name = key.strip().partition(".")
    if not (sep and dot and section and name):
        raise ValueError(f"config override {text!r}: expected SECTION.KEY=VALUE")
    try:
        value = tomllib.loads(f"v = {raw.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()
    return {section: {name: value}}


def load(path: str | Path | None = None, overrides: Mapping[str, Any] | None = None) -> dict:
    """Defaults, then the TOML file at ``path`` (if any), then ``overrides`` (command line)."""
    cfg = defaults()
    if path is not None:
        p = Path(path)
        try:
            text = p.read_text(encoding="utf-8")
        except OSError as exc:
            raise ConfigError(f"cannot read config file {p}: {exc.strerror or exc}") from exc
        except UnicodeDecodeError as exc:
            line = p.read_bytes()[:exc.start].count(b"\n") + 1
            raise ConfigError(f"{p}: not valid UTF-8 at byte {exc.start} (line {line}); a config "
                              "file must be UTF-8 text") from None
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(f"{p}: not valid TOML: {exc}") from exc
        cfg = merge(cfg, data, source=str(p))
    if overrides:
        cfg = merge(cfg, overrides, source="command line")
    return cfg


HEADER = """\
# fetchd configuration: every key with its built-in default.
# fetchd runs with no file at all; a file only needs the keys it changes.
# Validate a file with:  fetchd check-config PATH
# This file is generated by `fetchd config-defaults` from the schema in fetchd/config.py.

"""


def _toml_key(k: str) -> str:
    bare = k and all(c.isascii() and (c.isalnum() or c in "_-") for c in k)
    return k if bare else _toml_value(str(k))


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(i) for i in v) + "]"
    if isinstance(v, Mapping):  # an inline table, e.g. a tags.destinations item
        return "{" + ", ".join(f"{_toml_key(k)} = {_toml_value(i)}" for k, i in v.items()) + "}"
    raise TypeError(f"cannot write {type(v).__name__} as TOML")


def to_toml(cfg: Mapping[str, Any], with_docs: bool = True) -> str:
    """Render a config as TOML (with each key's doc as a comment), readable back by ``load``."""
    lines: list[str] = []
    for sec, table in cfg.items():
        lines.append(f"[{sec}]")
        for key, value in table.items():
            if with_docs and sec in SCHEMA and key in SCHEMA[sec]:
                lines.append(f"# {SCHEMA[sec][key].doc}")
            lines.append(f"{key} = {_toml_value(value)}")
        lines.append("")
    return "\n".join(lines)


def markdown_reference() -> str:
    """The config reference table for the README (``fetchd config-defaults --markdown``)."""
    rows = ["| key | default | meaning |", "|---|---|---|"]
    for sec, fields in SCHEMA.items():
        for key, f in fields.items():
            rows.append(f"| `{sec}.{key}` | `{_toml_value(f.default)}` | {f.doc} |")
    return "\n".join(rows) + "\n"


_register_driver_sections()
