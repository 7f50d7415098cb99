"""``fetchd grasp FILE.npz``: plan a saved grasp frame again, offline.

The manipulator saves each grasp's RGB-D frame and box beside its picture
(:mod:`fetchd.manipulation.frame_file`); this replans it with the current
planner and the config's ``[manipulation]`` knobs (``--config``, ``--set``),
prints the plan or the refusal, and with ``--save`` draws the picture. No
daemon, driver or robot: it never moves anything.
"""

from __future__ import annotations

import argparse
import json
import sys

from ..errors import FetchdError
from .commands import command


def _args(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", help="a grasp frame (.npz) saved beside a grasp picture")
    p.add_argument("--config", help="config file whose [manipulation] knobs to plan with")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="override a config key, e.g. manipulation.yaw_steps=72 (repeatable)")
    p.add_argument("--save", metavar="PNG", help="draw the grasp picture here")
    p.add_argument("--json", action="store_true", help="print the plan or refusal as JSON")


@command("grasp", "plan a saved grasp frame (.npz) again and print the plan or refusal", _args)
def grasp(args: argparse.Namespace) -> int:
    from .. import config as config_mod
    from ..manipulation.frame_file import load_grasp_frame
    from ..manipulation.params import GraspSettings
    from ..manipulation.plan import GraspRejected, plan_grasp
    try:
        overrides: dict = {}
        for text in args.set:
            for sec, values in config_mod.parse_override(text).items():
                overrides.setdefault(sec, {}).update(values)
        cfg = config_mod.load(args.config, overrides)
        settings = GraspSettings.from_mapping(cfg["manipulation"])
        saved = load_grasp_frame(args.file)
    except (FetchdError, ValueError) as exc:
        print(f"fetchd: {exc}", file=sys.stderr)
        return 1
    try:
        outcome = plan_grasp(saved.frame, saved.box, settings=settings)
    except GraspRejected as exc:
        outcome = exc
    if args.save:
        from ..manipulation.picture import grasp_picture, save_grasp_picture
        pic = grasp_picture(saved.frame, saved.box, outcome, settings=settings, label=saved.label)
        save_grasp_picture(args.save, pic.image)
    if isinstance(outcome, GraspRejected):
        doc = {"result": "rejected", "cause": outcome.cause.value, "reason": outcome.reason}
        text = f"{saved.label}: rejected ({outcome.cause.value}): {outcome.reason}"
    else:
        doc = {"result": "plan", **outcome.to_dict()}
        text = (f"{saved.label}: {outcome.kind} at ({outcome.x:.3f}, {outcome.y:.3f}, {outcome.z:.3f}) m, "
                f"yaw {outcome.yaw:+.2f} rad, width {outcome.width * 100:.1f} cm, opening "
                f"{outcome.opening * 100:.1f} cm, {len(outcome.alternatives)} alternatives")
    print(json.dumps(doc, default=float) if args.json else text)
    if args.save:
        print(f"picture: {args.save}", file=sys.stderr if args.json else sys.stdout)
    return 0
