"""Config loading: defaults, overlays, and an error naming key, value and what is allowed."""

import tomllib
from pathlib import Path

import pytest

from fetchd import config as config_mod
from fetchd.errors import ConfigError

ROOT = Path(__file__).resolve().parents[1]


def load_text(tmp_path, text):
    p = tmp_path / "fetchd.toml"
    p.write_text(text)
    return config_mod.load(p)


def test_defaults_need_no_file():
    cfg = config_mod.load()
    assert cfg["control"]["rate_hz"] == 50.0
    assert cfg["control"]["command_timeout"] == 0.5
    assert cfg["daemon"]["socket"] == "/run/fetchd/fetchd.sock"
    assert cfg["drivers"]["default"] == "fake"


def test_file_overrides_defaults(tmp_path):
    cfg = load_text(tmp_path, "[control]\nrate_hz = 100\n[drivers]\nbase = 'sim'\n")
    assert cfg["control"]["rate_hz"] == 100
    assert cfg["drivers"]["base"] == "sim"
    assert cfg["limits"]["max_linear"] == 0.5


@pytest.mark.parametrize("text,expected", [
    ("[control]\nrate_hz = 'fast'\n", r"control.rate_hz = 'fast': must be a finite number in \[1.0, 1000.0\]"),
    ("[control]\nrate_hz = 5000\n", r"control.rate_hz = 5000: must be a finite number in \[1.0, 1000.0\]"),
    ("[control]\nrate_hz = nan\n", r"control.rate_hz = nan: must be a finite number"),
    ("[limits]\nmax_linear = 0\n", r"limits.max_linear = 0: must be a finite number in \(0.0, 5.0\]"),
    ("[control]\nrat_hz = 50\n", r"unknown key 'control.rat_hz'; allowed keys in \[control\]: rate_hz"),
    ("[contrl]\nrate_hz = 50\n", r"unknown section \[contrl\]; allowed sections: \[daemon\]"),
    ("control = 5\n", r"'control' must be a table"),
    ("[daemon]\nsocket = 'relative.sock'\n", r"daemon.socket = 'relative.sock': must be an absolute path"),
    ("[daemon]\nsocket = '/" + "x" * 120 + "'\n", r"at most 107 bytes"),
    ("[daemon]\nallow_uids = 'root'\n", r"daemon.allow_uids = 'root': must be a list of integers >= 0"),
    ("[daemon]\nallow_uids = [-1]\n", r"must be a list of integers >= 0"),
    ("[daemon]\nlog_level = 'loud'\n", r"daemon.log_level = 'loud': must be one of: 'debug', 'info'"),
    ("[daemon]\nmax_clients = 2.5\n", r"daemon.max_clients = 2.5: must be an integer in \[1, 1024\]"),
    ("[fake]\nfaults_enabled = 'yes'\n", r"fake.faults_enabled = 'yes': must be true or false"),
    ("[fake]\nbase_fault = 'exploded'\n", r"fake.base_fault = 'exploded': must be one of: 'none', 'silent'"),
    ("[drivers]\ndefault = ''\n", r"drivers.default = '': must be a non-empty string"),
    ("[control]\nrate_hz = 20\nstall_timeout = 0.05\n", r"control.stall_timeout = 0.05: must be at least two loop periods"),
    ("[control]\nrate_hz = true\n", r"control.rate_hz = True: must be a finite number"),
])
def test_each_kind_of_bad_value_names_key_value_and_allowed(tmp_path, text, expected):
    with pytest.raises(ConfigError, match=expected):
        load_text(tmp_path, text)


def test_invalid_toml_and_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_text(tmp_path, "[control\n")
    with pytest.raises(ConfigError, match="cannot read config file"):
        config_mod.load(tmp_path / "absent.toml")


def test_command_line_overrides_are_validated():
    with pytest.raises(ConfigError, match="command line: daemon.socket"):
        config_mod.load(overrides={"daemon": {"socket": "nope"}})


def test_to_toml_round_trips():
    cfg = config_mod.defaults()
    assert config_mod.merge(config_mod.defaults(), tomllib.loads(config_mod.to_toml(cfg))) == cfg


def test_shipped_etc_file_is_the_documented_default():
    """etc/fetchd.toml documents every key with its default (regenerate with `fetchd config-defaults`)."""
    shipped = (ROOT / "etc" / "fetchd.toml").read_text()
    assert config_mod.load(ROOT / "etc" / "fetchd.toml") == config_mod.defaults()
    for section, fields in config_mod.SCHEMA.items():
        assert f"[{section}]" in shipped
        for key in fields:
            assert f"\n{key} = " in shipped, f"etc/fetchd.toml does not document {section}.{key}"


def test_readme_documents_every_key():
    readme = (ROOT / "README.md").read_text()
    missing = [f"{s}.{k}" for s, fields in config_mod.SCHEMA.items() for k in fields
               if f"`{s}.{k}`" not in readme]
    assert not missing, f"README config reference lacks {missing}; paste `fetchd config-defaults --markdown`"
