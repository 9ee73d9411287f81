"""Regenerate docs/evaluation_suite.md: a thin wrapper over :func:`pgv.evaluation.suite.main` (its ``--help``)."""

from pgv.evaluation.suite import main

if __name__ == "__main__":
    raise SystemExit(main())
