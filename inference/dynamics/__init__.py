"""inference.dynamics.step."""
