"""The Textual terminal UI (guided measurement and training)."""
