"""inference.truth.simulate."""
