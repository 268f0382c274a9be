"""Reproduce the seed papers (issue 18): run ``configs/seed00N.yaml``, set our numbers beside the
papers' (``paper_values.yaml``) and write ``reports/reproduction/`` (docs/reproduction.md)."""
