"""Simulated instruments behind real pseudo-terminals and a Modbus TCP server."""
