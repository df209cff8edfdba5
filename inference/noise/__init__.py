"""inference.noise."""
