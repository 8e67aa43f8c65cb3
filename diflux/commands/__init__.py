"""Sub-commands of the ``diflux`` command line (discovered by :mod:`diflux.cli`)."""
