"""Framed binary variometer (LEMI-025/036 style): ten GPS-timed 3-component samples per frame.

Frame layout in :mod:`diflux.drivers.protocols` (sync A5 5A, CRC-16).  A frame is sent after its
last sample was taken, so sample ``k`` of a frame that started arriving at host time ``t`` gets
``t - latency - (9 - k) * interval``; the GPS time of each sample goes to ``instrument_time``.
Components are named by ``orientation`` (``"hez"`` or ``"xyz"``), values in nT.
"""

from __future__ import annotations

from diflux.drivers.base import Sample
from diflux.drivers.protocols import (
    VARIO_FRAME_LEN,
    VARIO_SAMPLES,
    VARIO_SYNC,
    ProtocolError,
    decode_vario_frame,
)
from diflux.drivers.stream import StreamDevice
from diflux.drivers.transport import SyncFramer


def _check(frame: bytes) -> str | None:
    try:
        decode_vario_frame(frame)
    except ProtocolError as err:
        return str(err)
    return None


class LemiDevice(StreamDevice):
    """Framed binary variometer: ``LemiDevice(name, port, orientation="hez", ...)``."""

    def __init__(self, name: str, port: str, *, orientation: str = "hez", **kw):
        super().__init__(name, "variometer", port, **kw)
        if sorted(orientation) not in (sorted("hez"), sorted("xyz")):
            raise ValueError(f"orientation must be 'hez' or 'xyz', not {orientation!r}")
        self.components = tuple(orientation)
        self.framer = SyncFramer(VARIO_SYNC, VARIO_FRAME_LEN, _check)

    def decode(self, t_arrival: float, frame: bytes) -> list[Sample]:
        fr = decode_vario_frame(frame)
        status = "ok" if fr.gps_locked else "no gps"
        units = dict.fromkeys(self.components, "nT")
        out = []
        for k, row in enumerate(fr.samples):
            offset = (VARIO_SAMPLES - 1 - k) * fr.interval
            out.append(
                Sample(
                    self.stamp(t_arrival, offset),
                    dict(zip(self.components, row, strict=True)),
                    status,
                    self.name,
                    units,
                    fr.sample_time(k),
                )
            )
        return out
