"""The ``fetchd`` command: daemon, config check, demo and tools, as subcommands."""

from __future__ import annotations

import argparse
import sys

from .. import __version__
from .commands import COMMANDS

# importing a module registers its subcommands
from . import run_cmd, demo_cmd, tools_cmd, hil_cmd, grasp_cmd  # noqa: F401,E402


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="fetchd", description="fetch robot daemon and tools")
    parser.add_argument("--version", action="version", version=f"fetchd {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for cmd in COMMANDS.values():
        p = sub.add_parser(cmd.name, help=cmd.help, description=cmd.help)
        cmd.configure(p)
        p.set_defaults(_handler=cmd.handler)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "_handler", None):
        parser.print_help(sys.stderr)
        return 2
    return int(args._handler(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
