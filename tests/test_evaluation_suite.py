"""The evaluation suite script: one tiny dive end to end, and the aggregate rows' arithmetic."""

import math

import pytest

from pgv.evaluation import suite
from pgv.evaluation.report import PREDICTORS


def row(label, turbidity, *, auc, tp, predicted, on_target=0.5):
    precision = tp / predicted if predicted else math.nan
    return suite.DiveRow(
        label=label, turbidity=turbidity, dives=1, on_target_seg2=on_target, on_target_seg3=on_target,
        tracking_error_px=1.0, switches_per_100=2.0, exits=3, vertex_rows=100,
        auc=dict.fromkeys(PREDICTORS, auc), precision=dict.fromkeys(PREDICTORS, precision),
        recall=dict.fromkeys(PREDICTORS, tp / 3),
        true_positives=dict.fromkeys(PREDICTORS, tp), predicted=dict.fromkeys(PREDICTORS, predicted), centring_px=4.0,
    )


def test_aggregate_means_the_dives_ignores_undefined_auc_and_pools_precision():
    rows = [row("a", 1.0, auc=0.8, tp=1, predicted=10, on_target=0.2),
            row("b", 1.0, auc=math.nan, tp=0, predicted=0, on_target=0.6),
            row("c", 1.0, auc=0.6, tp=3, predicted=10, on_target=1.0)]
    mean = suite.aggregate(rows, label="mean", turbidity=1.0)
    assert mean.dives == 3 and mean.exits == 9 and mean.vertex_rows == 300
    assert mean.on_target_seg2 == pytest.approx(0.6)
    assert mean.auc["paper"] == pytest.approx(0.7)
    assert mean.precision["velocity"] == pytest.approx(4 / 20)
    assert mean.recall["velocity"] == pytest.approx(4 / 9)


def test_summary_rows_put_each_turbidity_mean_after_its_dives_and_all_dives_last():
    rows = [row(f"seed {s}", t, auc=0.5, tp=1, predicted=2) for t in (1.0, 2.5) for s in (1, 2)]
    labels = [r.label for r in suite.summary_rows(rows)]
    assert labels == ["seed 1", "seed 2", "**mean of 2**", "seed 1", "seed 2", "**mean of 2**", "**all 4 dives**"]
    table = suite.markdown_table(suite.summary_rows(rows))
    assert table.count("\n") == 2 + 7 and "| **all 4 dives** | all |" in table


def test_one_tiny_dive_end_to_end(tmp_path, capsys):
    out = tmp_path / "suite.md"
    args = ["--seeds", "1", "--turbidity", "1", "--size", "160x90", "--duration", "2", "--fps", "10", "--jobs", "1",
            "--out", str(out)]
    assert suite.main(args) == 0
    text = out.read_text(encoding="utf-8")
    assert text == capsys.readouterr().out
    assert "scripts/evaluation_suite.py --seeds 1 --turbidity 1" in text
    lines = [line for line in text.splitlines() if line.startswith("| ")]
    assert len(lines) == 3  # header, the dive, its turbidity's mean
    assert lines[1].startswith("| seed 1 | 1 |") and lines[1].count("|") == lines[0].count("|")
    assert "Mean ROC AUC, best first:" in text
