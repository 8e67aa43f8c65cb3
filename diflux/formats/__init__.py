"""Readers and writers of observatory file formats (pure, no UI or instrument code)."""
