"""GSM-90-style Overhauser magnetometer: text lines ``hhmmss.s FFFFF.FF EE`` (F in nT).

The instrument's time of day goes to ``instrument_time`` (its date taken from the host clock,
across midnight correctly); the error code ``EE`` is 0 for a good reading, else the sample's
status is ``"err EE"``.  Values: ``{"f": nT}``.
"""

from __future__ import annotations

from diflux.drivers.base import Sample
from diflux.drivers.protocols import day_time_near, decode_gsm90
from diflux.drivers.stream import StreamDevice
from diflux.drivers.transport import LineFramer


class Gsm90Device(StreamDevice):
    """Overhauser magnetometer on a serial port: ``Gsm90Device(name, port, ...)``."""

    def __init__(self, name: str, port: str, **kw):
        super().__init__(name, "scalar", port, **kw)
        self.framer = LineFramer(b"\r\n", 60)

    def decode(self, t_arrival: float, frame: bytes) -> list[Sample]:
        sod, f, err = decode_gsm90(frame)
        host = self.stamp(t_arrival)
        inst = day_time_near(sod, host)
        status = "ok" if err == 0 else f"err {err:02d}"
        return [Sample(host, {"f": f}, status, self.name, {"f": "nT"}, inst)]
