"""A serial instrument: a :class:`SerialTransport`, a framer and a pure frame decoder."""

from __future__ import annotations

import time
from abc import abstractmethod
from collections.abc import Callable

from diflux.drivers.base import Clock, Device, ReadResult, Sample
from diflux.drivers.protocols import ProtocolError
from diflux.drivers.transport import LineFramer, SerialTransport, SyncFramer


class StreamDevice(Device):
    """Base of the serial devices: reads chunks, frames them, decodes each frame to samples.

    Subclasses set ``self.framer`` and implement :meth:`decode` (one frame -> samples).  Bytes
    skipped before the first good frame after (re)opening are the normal resynchronisation and
    not counted as rejected; complete frames that do not decode always are.
    """

    framer: LineFramer | SyncFramer

    def __init__(
        self,
        name: str,
        role: str,
        port: str,
        *,
        baudrate: int = 9600,
        latency: float = 0.0,
        timeout: float = 0.2,
        clock: Clock = time.time,
        raw_sink: Callable[[float, bytes], None] | None = None,
    ):
        super().__init__(name, role, latency=latency, timeout=timeout, clock=clock)
        self.transport = SerialTransport(
            port, baudrate=baudrate, timeout=timeout, clock=clock, raw_sink=raw_sink
        )
        self._got_frame = False

    @property
    def endpoint(self) -> str:
        return self.transport.port

    def open(self) -> None:
        self.framer.reset()
        self._got_frame = False
        self.transport.open()

    def close(self) -> None:
        self.transport.close()

    def read(self) -> ReadResult:
        t, data = self.transport.read_chunk()
        result = ReadResult()
        if not data:
            return result
        frames, garbage = self.framer.feed(t, data)
        if self._got_frame:
            result.rejected.extend(garbage)
        for t0, frame in frames:
            try:
                result.samples.extend(self.decode(t0, frame))
                self._got_frame = True
            except ProtocolError as err:
                result.rejected.append(str(err))
        return result

    @abstractmethod
    def decode(self, t_arrival: float, frame: bytes) -> list[Sample]:
        """Samples from one frame whose first byte arrived at host time ``t_arrival``."""
