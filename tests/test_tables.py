"""The cells of the tables (reports/tables.py): a column formatted at once gives each cell's own string."""

import numpy as np
import pytest

from pgv.reports.tables import SCHEMAS, format_cells, format_value


def _values(seed):
    rng = np.random.default_rng(seed)
    spread = rng.normal(0, 1, 3000) * 10.0 ** rng.integers(-15, 16, 3000)
    # The exceptions: non-finite cells are empty, and a negative value that rounds to zero has no minus sign.
    special = [0.0, -0.0, np.nan, np.inf, -np.inf, -1e-12, -4e-4, -5e-4, -4.999e-4, -0.05, -0.5, 1e300, -1e-300]
    return np.concatenate([spread, special, np.round(spread, 3), -np.abs(np.round(spread, 2))])


@pytest.mark.parametrize("fmt", sorted({c.fmt for s in SCHEMAS for c in s.columns} - {"s", "b", "d"} | {".3e"}))
def test_a_float_column_is_its_cells_formatted_one_by_one(fmt):
    values = _values(len(fmt))
    assert format_cells(values, fmt) == [format_value(float(v), fmt) for v in values]
    assert format_cells(np.arange(-5, 6), fmt) == [format_value(float(v), fmt) for v in range(-5, 6)]
    mixed = np.array([1.25, None, -0.0, float("nan")], dtype=object)
    assert format_cells(mixed, fmt) == [format_value(v, fmt) for v in mixed]
    if fmt.endswith("f"):
        assert format_cells(np.array([-0.0, -1e-9]), fmt) == [format(0.0, fmt)] * 2


def test_formatted_cells_have_no_minus_zero_and_no_text_for_non_finite_values():
    assert format_cells(np.array([np.nan, np.inf, -np.inf, -0.0001, -0.0]), ".3f") == ["", "", "", "0.000", "0.000"]
    assert format_cells(np.array([-0.0, -1.5]), ".9g") == ["0", "-1.5"]
