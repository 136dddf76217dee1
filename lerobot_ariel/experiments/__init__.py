"""The paper's experiments as sweeps of stock command lines: plans, engines, reports (``ariel-experiment``)."""
