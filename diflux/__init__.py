"""diflux."""
