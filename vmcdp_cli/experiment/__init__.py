"""Experiments on a Scenario: the closed-loop simulator, runs, comparisons, benchmarks, sweeps, pre-flight."""
