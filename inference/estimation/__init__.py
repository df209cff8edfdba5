"""inference.estimation."""
