"""Socket methods for navigation: explore, goto, approach, home, set_home, map, navigation.

Each returns at once (the job runs on the navigator's thread); progress and the
final ``reached`` / ``failed`` arrive as ``navigation`` events. Targets are
named as the mission names destinations: a COCO class (``"cup"``); people
(``"person:NAME"``) and tag bins (``"tag:ID"``) are refused with a message
until face and tag navigation is wired to the navigator.
"""

from __future__ import annotations

import base64
from typing import Any

from ..errors import CommandRejected
from ..navigation.navigator import NavigationError, Navigator
from ..perception.targets import validate_target
from .methods import MethodTable, Param


def register_navigation(table: MethodTable, nav: Navigator, detector_names) -> None:
    def run(fn, *args):
        try:
            return fn(*args)
        except NavigationError as exc:
            raise CommandRejected(str(exc)) from None

    def approach(p: dict[str, Any]) -> Any:
        target = p["target"]
        if target.startswith(("person:", "tag:")):
            raise CommandRejected(f"target {target!r}: approaching people and tag bins is not "
                                  f"available yet; name an object class, e.g. 'cup'")
        name = validate_target(target, detector_names())
        return run(nav.approach, name, p["mode"])

    def map_(p: dict[str, Any]) -> Any:
        png = nav.map_png()
        return {"png_base64": base64.b64encode(png).decode("ascii"), "bytes": len(png),
                "resolution": nav.grid.resolution, "size": nav.grid.size, "last_saved": nav.last_map}

    table.register("explore", lambda p: run(nav.explore, p["action"]), [
        Param("action", "string", required=False, default="start",
              choices=("start", "pause", "resume", "cancel"), doc="what to do with exploration")],
        doc="explore the home (frontier exploration in mapped mode)")
    table.register("goto", lambda p: run(nav.goto, p["x"], p["y"]), [
        Param("x", "number", doc="world x, m"), Param("y", "number", doc="world y, m")],
        doc="plan and drive to a map position")
    table.register("approach", approach, [
        Param("target", "string", doc="COCO class, e.g. 'cup' or 'sports ball'"),
        Param("mode", "string", required=False, nullable=True, choices=("mapped", "vision"),
              doc="navigation mode (default: navigation.mode)")],
        doc="search until the target is confirmed, then approach it to the standoff")
    table.register("home", lambda p: run(nav.go_home), [], doc="return to the home pose")
    table.register("set_home", lambda p: nav.set_home(), [], doc="record the current pose as home")
    table.register("cancel", lambda p: nav.cancel(), [], doc="cancel the navigation job")
    table.register("navigation", lambda p: nav.status(), [], doc="the navigator's state")
    table.register("map", map_, [], doc="the occupancy grid as a PNG (base64)")
