"""Error types shared by diflux: one clear message for the user, never a traceback."""

from __future__ import annotations


class DifluxError(Exception):
    """Base class: ``str(err)`` is a complete message a user can act on."""


class InputError(DifluxError):
    """Unusable input (a file, a reading, a device answer).  Exit code 2 on the command line.

    ``source`` names the file or device, ``where`` the line, reading or register; both are
    put in front of the message.
    """

    def __init__(self, message: str, source: str | None = None, where: str | None = None):
        self.source = source
        self.where = where
        self.reason = message
        prefix = ": ".join(x for x in (source, where) if x)
        super().__init__(f"{prefix}: {message}" if prefix else message)
