"""The evaluation suite script: one tiny dive end to end, and the aggregate rows' arithmetic."""

import math

import pytest

from pgv.evaluation import suite
from pgv.evaluation.report import PREDICTORS


def row(label, turbidity, *, auc, caught, events=4, removals=10, leaving=2, on_target=0.5, config="c/p"):
    return suite.DiveRow(
        config=config, label=label, turbidity=turbidity, dives=1, on_target_seg2=on_target, on_target_seg3=on_target,
        drift_px=1.0, tracking_error_px=1.0, median_track=20.0, removed_per_frame=0.1, exit_events=events,
        caught=caught, removals=removals, removals_leaving=leaving, exits=3, vertex_rows=100,
        auc=dict.fromkeys(PREDICTORS, auc), lookahead_rows=50, lookahead_labelled=45, lookahead_agree=44,
        lookahead_exits=4, lookahead_found=3, centring_px=4.0,
    )


def test_aggregate_means_the_dives_ignores_undefined_auc_and_pools_counts():
    rows = [row("a", 1.0, auc=0.8, caught=1, on_target=0.2),
            row("b", 1.0, auc=math.nan, caught=0, removals=0, leaving=0, on_target=0.6),
            row("c", 1.0, auc=0.6, caught=3, leaving=5, on_target=1.0)]
    mean = suite.aggregate(rows, label="mean", turbidity=1.0)
    assert mean.dives == 3 and mean.exits == 9 and mean.vertex_rows == 300 and mean.base_rate == pytest.approx(0.03)
    assert mean.on_target_seg2 == pytest.approx(0.6)
    assert mean.auc["paper"] == pytest.approx(0.7)
    assert mean.recall == pytest.approx(4 / 12) and mean.precision == pytest.approx(7 / 20)
    assert mean.labelled == pytest.approx(135 / 150) and mean.agreement == pytest.approx(132 / 135)
    assert mean.exits_found == pytest.approx(9 / 12)


def test_summary_rows_put_each_turbidity_mean_after_its_dives_and_all_dives_last_per_configuration():
    rows = [row(f"seed {s}", t, auc=0.5, caught=1, config=c) for c in ("x/every", "y/hybrid") for t in (1.0, 2.5)
            for s in (1, 2)]
    labels = [(r.config, r.label) for r in suite.summary_rows(rows)]
    one = ["seed 1", "seed 2", "**mean of 2**", "seed 1", "seed 2", "**mean of 2**", "**all 4 dives**"]
    assert labels == [("x/every", label) for label in one] + [("y/hybrid", label) for label in one]
    table = suite.markdown_table(suite.summary_rows(rows))
    assert table.count("\n") == 2 + 14 and "| `y/hybrid` | **all 4 dives** | all |" in table


def test_configurations_are_rule_slash_policy():
    assert suite.parse_configs("paper/every, contribution/hybrid") == (("paper", "every"), ("contribution", "hybrid"))
    with pytest.raises(ValueError, match="RULE/POLICY"):
        suite.parse_configs("paper")


def test_one_tiny_dive_end_to_end(tmp_path, capsys):
    out = tmp_path / "suite.md"
    args = ["--seeds", "1", "--turbidity", "1", "--size", "160x90", "--duration", "2", "--fps", "10", "--jobs", "1",
            "--out", str(out)]
    assert suite.main(args) == 0
    text = out.read_text(encoding="utf-8")
    assert text == capsys.readouterr().out
    assert "scripts/evaluation_suite.py --seeds 1 --turbidity 1" in text
    lines = [line for line in text.splitlines() if line.startswith("| ")]
    n = len(suite.DEFAULT_CONFIGS)
    assert len(lines) == 1 + 2 * n  # header, then per configuration the dive and its turbidity's mean
    assert lines[1].startswith("| `paper/every` | seed 1 | 1 |") and lines[1].count("|") == lines[0].count("|")
    assert "`contribution/hybrid`: " in text and "removed before leaving" in text
