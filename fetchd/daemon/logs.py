"""Logging set-up: journald under systemd, timestamped stderr everywhere else.

Three destinations, chosen once at start-up by :func:`setup_logging`:

``journal``
    Under systemd, with systemd-python installed (the ``systemd`` extra):
    records go to journald through ``systemd.journal.JournalHandler`` as
    structured entries, so ``journalctl -u fetchd -p warning`` filters on the
    real priority and each entry carries ``LOGGER=``, ``CODE_FILE=`` and
    ``CODE_LINE=`` fields.
``prefix``
    Under systemd without systemd-python, when stderr *is* the journal stream
    (``$JOURNAL_STREAM`` matches it): one line per record with an sd-daemon(3)
    ``<N>`` priority prefix, which journald strips and turns into the entry's
    priority. No timestamp, since journald adds its own. Every line of a
    multi-line record (a traceback) gets the prefix, because journald reads a
    stream line by line and an unprefixed line would be logged at INFO.
``stderr``
    Otherwise (a terminal, a test, a container without journald): plain lines
    with a timestamp, level and logger name.

The daemon calls this before anything logs; calling it again replaces the
handler it installed, so tests and ``fetchd run --log-level`` can change it.
"""

from __future__ import annotations

import logging
import os
import sys
from typing import Mapping, TextIO

from .systemd import running_under_systemd, stderr_is_journal

__all__ = ["setup_logging", "JOURNAL_SOCKET", "PriorityPrefixFormatter", "LEVELS"]

#: Where journald listens for native entries; JournalHandler writes here. Checked
#: before choosing it, so a container that sets INVOCATION_ID but has no
#: journald falls back to stderr instead of failing on every record.
JOURNAL_SOCKET = "/run/systemd/journal/socket"

#: The level names accepted (the same as config ``daemon.log_level``).
LEVELS = {"debug": logging.DEBUG, "info": logging.INFO,
          "warning": logging.WARNING, "error": logging.ERROR}

SYSLOG_IDENTIFIER = "fetchd"

# syslog(3) priorities, as sd-daemon(3) defines the <N> prefixes.
_PRIORITY = ((logging.CRITICAL, 2), (logging.ERROR, 3), (logging.WARNING, 4),
             (logging.INFO, 6))
_DEBUG_PRIORITY = 7

_PLAIN_FORMAT = "%(asctime)s.%(msecs)03d %(levelname)-7s %(name)s: %(message)s"
_PLAIN_DATEFMT = "%Y-%m-%d %H:%M:%S"
_JOURNAL_FORMAT = "%(name)s: %(message)s"

_MARK = "_fetchd_handler"


def syslog_priority(levelno: int) -> int:
    """The syslog priority (0-7) for a logging level."""
    for threshold, prio in _PRIORITY:
        if levelno >= threshold:
            return prio
    return _DEBUG_PRIORITY


class PriorityPrefixFormatter(logging.Formatter):
    """Formats a record and puts ``<N>`` in front of each of its lines (sd-daemon(3))."""

    def format(self, record: logging.LogRecord) -> str:
        prefix = f"<{syslog_priority(record.levelno)}>"
        text = super().format(record)
        return "\n".join(prefix + line for line in text.splitlines() or [""])


def _journal_handler_class():
    """systemd-python's JournalHandler, or None when the ``systemd`` extra is not installed."""
    try:
        from systemd.journal import JournalHandler
    except ImportError:
        return None
    return JournalHandler


def setup_logging(level: str, *, stream: TextIO | None = None,
                  environ: Mapping[str, str] | None = None,
                  use_journal_handler: bool | None = None) -> logging.Handler:
    """Configure the root logger for ``level`` and return the handler installed.

    ``level`` is one of :data:`LEVELS` (``daemon.log_level``); anything else is
    a ValueError naming the allowed values. ``stream`` is where stderr output
    goes (default ``sys.stderr``; its file descriptor is what is compared with
    ``$JOURNAL_STREAM``); ``environ`` defaults to ``os.environ``.
    ``use_journal_handler`` forces (True) or forbids (False) the journald
    handler; None picks it when running under systemd with systemd-python
    installed and journald's socket present. The handler has attribute
    ``destination``: ``"journal"``, ``"prefix"`` or ``"stderr"``.
    """
    key = level.lower() if isinstance(level, str) else level
    if key not in LEVELS:
        raise ValueError(f"log level {level!r} is not one of: {', '.join(LEVELS)}")
    env = os.environ if environ is None else environ
    out = sys.stderr if stream is None else stream
    under_systemd = running_under_systemd(env)

    handler: logging.Handler
    journal_cls = _journal_handler_class()
    if use_journal_handler is None:
        use_journal_handler = (under_systemd and journal_cls is not None
                               and os.path.exists(JOURNAL_SOCKET))
    if use_journal_handler:
        if journal_cls is None:
            raise ValueError("the journald handler needs systemd-python: "
                             "pip install 'fetchd[systemd]'")
        handler = journal_cls(SYSLOG_IDENTIFIER=SYSLOG_IDENTIFIER)
        handler.setFormatter(logging.Formatter(_JOURNAL_FORMAT))
        destination = "journal"
    elif under_systemd and _stream_is_journal(out, env):
        handler = logging.StreamHandler(out)
        handler.setFormatter(PriorityPrefixFormatter(_JOURNAL_FORMAT))
        destination = "prefix"
    else:
        handler = logging.StreamHandler(out)
        handler.setFormatter(logging.Formatter(_PLAIN_FORMAT, _PLAIN_DATEFMT))
        destination = "stderr"
    handler.destination = destination  # type: ignore[attr-defined]
    setattr(handler, _MARK, True)

    root = logging.getLogger()
    for old in [h for h in root.handlers if getattr(h, _MARK, False)]:
        root.removeHandler(old)
        old.close()
    root.addHandler(handler)
    root.setLevel(LEVELS[key])
    return handler


def _stream_is_journal(stream: TextIO, env: Mapping[str, str]) -> bool:
    try:
        fd = stream.fileno()
    except (AttributeError, OSError, ValueError):
        return False
    return stderr_is_journal(env, fd)
