"""A tiny subcommand registry shared by the ``fetchd`` command line.

Each feature module adds its own subcommands (``run``, ``check-config``,
``demo``, later ``sim snapshot``, ``model export``, ``detect``) without the
entry point having to know them all; a subcommand whose optional dependency
is missing imports it inside its handler and fails with a clear message.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from typing import Callable


@dataclass(frozen=True)
class Command:
    name: str
    help: str
    configure: Callable[[argparse.ArgumentParser], None]
    handler: Callable[[argparse.Namespace], int]


COMMANDS: dict[str, Command] = {}


def command(name: str, help: str, configure: Callable[[argparse.ArgumentParser], None] = lambda p: None):
    """Decorator: register ``handler(args) -> exit code`` as ``fetchd NAME``."""
    def wrap(handler: Callable[[argparse.Namespace], int]):
        COMMANDS[name] = Command(name, help, configure, handler)
        return handler
    return wrap
