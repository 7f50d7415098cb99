"""A pytest plugin that names the driver the conformance suite runs against.

Load it with ``-p fetchd.testing.pytest_plugin`` and pass ``--fetchd-driver NAME``
(plus optionally ``--fetchd-config PATH``, ``--fetchd-set SECTION.KEY=VALUE``,
``--fetchd-realtime``); it offers the session fixture ``fetchd_rig_factory``,
which :class:`fetchd.testing.conformance.TestRegisteredDriver` asks for. This is
how ``python -m fetchd.testing.conformance`` runs the suite, and how a CI job or
the hardware-in-the-loop harness can run it inside a bigger pytest session.

A driver that cannot load (unknown name, missing extra, bad config) is a usage
error when pytest starts -- one message, not forty failing tests.
"""

from __future__ import annotations

from typing import Any

import pytest

from ..config import parse_override
from ..errors import FetchdError
from .driver_rig import registered_rig

_FACTORY = pytest.StashKey[Any]()
_NAME = pytest.StashKey[str]()


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("fetchd", "fetchd driver conformance")
    group.addoption("--fetchd-driver", metavar="NAME", help="registered driver to test")
    group.addoption("--fetchd-config", metavar="PATH", help="fetchd TOML config the driver reads")
    group.addoption("--fetchd-set", metavar="SECTION.KEY=VALUE", action="append", default=[],
                    help="config override, the value in TOML syntax (repeatable)")
    group.addoption("--fetchd-realtime", action="store_true",
                    help="run a driver that imposes no clock on the host's monotonic clock "
                         "(real devices) instead of a manual clock")


def pytest_configure(config: pytest.Config) -> None:
    name = config.getoption("fetchd_driver")
    if not name:
        return
    overrides: dict[str, dict[str, Any]] = {}
    try:
        for text in config.getoption("fetchd_set"):
            for section, table in parse_override(text).items():
                overrides.setdefault(section, {}).update(table)
        factory = registered_rig(name, config.getoption("fetchd_config"), overrides,
                                 realtime=config.getoption("fetchd_realtime"))
    except (FetchdError, ValueError) as exc:
        raise pytest.UsageError(f"fetchd conformance: {exc}") from None
    config.stash[_FACTORY] = factory
    config.stash[_NAME] = name


def pytest_report_header(config: pytest.Config) -> str | None:
    if _NAME not in config.stash:
        return None
    clock = "monotonic" if config.getoption("fetchd_realtime") else "manual"
    return (f"fetchd driver under test: {config.stash[_NAME]} (clock: the driver's own, "
            f"else {clock})")


@pytest.fixture(scope="session")
def fetchd_rig_factory(pytestconfig: pytest.Config):
    """The ``(provider, clock)`` factory for the driver named by ``--fetchd-driver``."""
    if _FACTORY not in pytestconfig.stash:
        pytest.fail("no driver to test: pass --fetchd-driver NAME")
    return pytestconfig.stash[_FACTORY]
