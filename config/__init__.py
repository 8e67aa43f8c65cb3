"""Bundled YAML profiles: the default station and the simulated instruments."""
