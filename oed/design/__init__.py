"""oed.design.local."""
