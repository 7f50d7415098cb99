"""Where logs go: journald (native or via <N> prefixes) under systemd, timestamped stderr otherwise."""

from __future__ import annotations

import io
import logging
import os
import re

import pytest

from fetchd.daemon import logs
from fetchd.daemon.logs import PriorityPrefixFormatter, setup_logging
from fetchd.daemon.systemd import stderr_is_journal


@pytest.fixture(autouse=True)
def restore_root_logger():
    root = logging.getLogger()
    handlers, level = list(root.handlers), root.level
    yield
    for h in list(root.handlers):
        if h not in handlers:
            root.removeHandler(h)
            h.close()
    root.setLevel(level)


@pytest.fixture
def no_systemd_python(monkeypatch):
    """Behave as if the ``systemd`` extra were not installed."""
    monkeypatch.setattr(logs, "_journal_handler_class", lambda: None)


@pytest.fixture
def journal_file(tmp_path):
    """A file standing in for the journal stream, and the JOURNAL_STREAM naming it."""
    f = open(tmp_path / "journal-stream", "w+", encoding="utf-8")
    st = os.fstat(f.fileno())
    yield f, {"JOURNAL_STREAM": f"{st.st_dev}:{st.st_ino}",
              "INVOCATION_ID": "0123456789abcdef0123456789abcdef"}
    f.close()


def test_plain_stderr_with_timestamps():
    out = io.StringIO()
    handler = setup_logging("info", stream=out, environ={})
    assert handler.destination == "stderr"
    log = logging.getLogger("fetchd.test")
    log.info("drivers open")
    log.debug("not shown at info")
    line, = out.getvalue().splitlines()
    assert re.fullmatch(r"\d{4}-\d\d-\d\d \d\d:\d\d:\d\d\.\d{3} INFO    fetchd\.test: drivers open",
                        line), line


def test_priority_prefixes_on_the_journal_stream(no_systemd_python, journal_file):
    f, env = journal_file
    handler = setup_logging("debug", stream=f, environ=env)
    assert handler.destination == "prefix"
    log = logging.getLogger("fetchd.test")
    log.debug("d")
    log.info("i")
    log.warning("w")
    log.error("e")
    log.critical("c")
    try:
        raise RuntimeError("boom")
    except RuntimeError:
        log.exception("loop crashed")
    f.flush()
    f.seek(0)
    lines = f.read().splitlines()
    assert lines[:5] == ["<7>fetchd.test: d", "<6>fetchd.test: i", "<4>fetchd.test: w",
                         "<3>fetchd.test: e", "<2>fetchd.test: c"]
    tb = lines[5:]
    assert tb[0] == "<3>fetchd.test: loop crashed" and tb[-1] == "<3>RuntimeError: boom"
    assert len(tb) > 3 and all(line.startswith("<3>") for line in tb), \
        "every traceback line must carry the priority, or journald logs it at INFO"


def test_inherited_journal_stream_that_is_not_our_stderr_gets_plain_lines(no_systemd_python,
                                                                         journal_file):
    """A child that inherited JOURNAL_STREAM but writes elsewhere must not emit <N> prefixes."""
    _, env = journal_file
    out = io.StringIO()  # no file descriptor at all
    assert setup_logging("info", stream=out, environ=env).destination == "stderr"
    with open(os.devnull, "w") as other:
        assert not stderr_is_journal(env, other.fileno())
        assert setup_logging("info", stream=other, environ=env).destination == "stderr"


@pytest.mark.parametrize("value", ["", "garbage", "1:2:3", "a:b"])
def test_malformed_journal_stream_is_not_the_journal(value):
    assert not stderr_is_journal({"JOURNAL_STREAM": value}, 2)


def test_formatter_prefixes_empty_message():
    rec = logging.LogRecord("x", logging.WARNING, __file__, 1, "", None, None)
    assert PriorityPrefixFormatter("%(message)s").format(rec) == "<4>"


def test_journal_handler_chosen_when_available(monkeypatch, tmp_path, journal_file):
    journal = pytest.importorskip("systemd.journal", reason="systemd-python is not installed "
                                  "(pip install 'fetchd[systemd]')")
    fake_socket = tmp_path / "journal.socket"
    fake_socket.touch()
    monkeypatch.setattr(logs, "JOURNAL_SOCKET", str(fake_socket))
    f, env = journal_file
    handler = setup_logging("warning", stream=f, environ=env)
    assert isinstance(handler, journal.JournalHandler)
    assert handler.destination == "journal"
    assert logging.getLogger().level == logging.WARNING
    # Without journald's socket (a container that sets INVOCATION_ID), fall back to the stream.
    monkeypatch.setattr(logs, "JOURNAL_SOCKET", str(tmp_path / "absent"))
    assert setup_logging("info", stream=f, environ=env).destination == "prefix"
    # Not under systemd: never the journal, even with systemd-python installed.
    assert setup_logging("info", stream=io.StringIO(), environ={}).destination == "stderr"


def test_forcing_the_journal_without_systemd_python_names_the_extra(no_systemd_python):
    with pytest.raises(ValueError, match=r"pip install 'fetchd\[systemd\]'"):
        setup_logging("info", environ={}, use_journal_handler=True)


def test_bad_level_names_the_allowed_ones():
    with pytest.raises(ValueError, match="'loud' is not one of: debug, info, warning, error"):
        setup_logging("loud", environ={})


def test_setting_up_again_replaces_the_handler():
    root = logging.getLogger()
    before = len(root.handlers)
    first = setup_logging("info", stream=io.StringIO(), environ={})
    second = setup_logging("DEBUG", stream=io.StringIO(), environ={})
    assert first not in root.handlers and second in root.handlers
    assert len(root.handlers) == before + 1
    assert root.level == logging.DEBUG
