"""inference.workflows."""
