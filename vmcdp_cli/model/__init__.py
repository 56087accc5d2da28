"""The problem: systems, costs, constraints, grids, the PCP line, reference points, tracking and adaptation."""
