"""The README documents every CSV column as its schema declares it (reports/tables.py), and the set-up commands."""

from pathlib import Path

from pgv.reports.tables import SCHEMAS

README = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")


def test_every_table_is_documented_as_its_schema_declares_it():
    for schema in SCHEMAS:
        assert f"`{schema.file_name}`" in README
        assert schema.markdown() in README, f"README's table of {schema.file_name} differs from reports/tables.py"


def test_setup_commands_are_given():
    assert "make demo" in README and "make test" in README
