"""Exception types shared across fetchd.

Every error a user can cause carries a message that says what was wrong and
what is allowed, because these messages travel verbatim to ``fetchctl`` and the
logs; nobody should have to read the source to understand a refusal.
"""


class FetchdError(Exception):
    """Base class for all fetchd errors."""


class ConfigError(FetchdError):
    """A configuration file or value is invalid (names the key, value and what is allowed)."""


class DriverError(FetchdError):
    """A driver failed to open, read or command its device."""


class DriverUnavailable(DriverError):
    """A driver name is unknown, or its optional dependency is not installed."""


class DriverTimeout(DriverError):
    """A device did not answer in time (e.g. a camera produced no frame)."""


class CommandRejected(FetchdError):
    """A motion command was refused (non-finite, out of limits, e-stop latched, ...).

    A rejected command never causes motion: the check happens before anything
    reaches a driver.
    """
