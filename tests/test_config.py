"""TOML config: command line > file > defaults; unknown keys and bad files are usage errors."""

import pytest

from pgv.cli.config import load_config, resolve
from pgv.errors import UsageError


def test_command_table_wins_over_top_level(tmp_path):
    cfg = tmp_path / "pgv.toml"
    cfg.write_text('hfov = 100\nrule = "paper"\n[analyze]\nrule = "contribution"\nfoas = 12\n', encoding="utf-8")
    got = load_config(cfg, "analyze")
    assert got == {"hfov": 100, "rule": "contribution", "foas": 12}


def test_command_line_wins_over_file():
    merged = resolve({"foas": 7, "rule": None}, {"foas": 12, "rule": "contribution"}, {"foas", "rule"}, "f")
    assert merged == {"foas": 7, "rule": "contribution"}


def test_dashes_become_underscores(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text("pitch-kp = 0.1\n", encoding="utf-8")
    assert load_config(cfg, "analyze") == {"pitch_kp": 0.1}


@pytest.mark.parametrize(
    ("text", "message"),
    [("foas = = 3", "not valid TOML"), ("analyze = 3", "must be a table")],
)
def test_bad_files(tmp_path, text, message):
    cfg = tmp_path / "c.toml"
    cfg.write_text(text, encoding="utf-8")
    with pytest.raises(UsageError, match=message):
        load_config(cfg, "analyze")


def test_missing_file_and_unknown_key(tmp_path):
    with pytest.raises(UsageError, match="does not exist"):
        load_config(tmp_path / "nope.toml", "analyze")
    with pytest.raises(UsageError, match="unknown option"):
        resolve({}, {"fooas": 3}, {"foas"}, "c.toml")
