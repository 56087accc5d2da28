"""Figures drawn from result files only (a run, a comparison, a sweep, a scaling bench)."""
