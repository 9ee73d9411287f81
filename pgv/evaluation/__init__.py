"""Evaluation (``pgv.evaluation``): metrics against a truth, exit labels and predictors, the report of a run, the
evaluation suite over many dives, the closed loop's centring and the paper's Fig. 2 (docs/design.md, "Layout")."""
