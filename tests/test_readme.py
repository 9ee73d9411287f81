"""The README documents every CSV column (with its unit) and the two set-up commands."""

from pathlib import Path

from pgv.reports.tables import SCHEMAS

README = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")


def test_every_column_of_every_table_is_documented_with_its_unit():
    for schema in SCHEMAS:
        assert f"`{schema.file_name}`" in README
        for column in schema.columns:
            assert f"| `{column.name}` | {column.unit} |" in README, column.name


def test_setup_commands_are_given():
    assert "make demo" in README and "make test" in README
