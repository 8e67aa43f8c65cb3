"""Simulated instrument physics and their frames: fluxgate lines, variometer frames, GSM-90
lines and Modbus registers, all sampling one :class:`~diflux.sim.field.FieldModel`.

Each class turns a schedule time ``t`` (POSIX s) into the bytes (or registers) the instrument
would send, using the pure encoders of :mod:`diflux.drivers.protocols`; the servers in
:mod:`diflux.sim.servers` put them on the ports.  Noise is seeded per sample index, so runs are
reproducible.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from diflux.drivers.base import utc_from_timestamp
from diflux.drivers.protocols import (
    VARIO_SAMPLES,
    LineFormat,
    RegisterMap,
    encode_gsm90,
    encode_line,
    encode_registers,
    encode_vario_frame,
)
from diflux.sim.faults import SerialFaults
from diflux.sim.field import FieldModel
from diflux.sim.theodolite import SimulatedFluxgate

DAY = 86400.0


def _noise(seed: int, key: int, n: int, sigma: float) -> np.ndarray:
    if sigma <= 0:
        return np.zeros(n)
    return np.random.default_rng([seed, key & 0x7FFFFFFF]).normal(0.0, sigma, n)


@dataclass
class VariometerPhysics:
    """A three-axis variometer: HEZ axes turned to azimuth ``azimuth_deg`` or XYZ (geographic).

    Readings are ``B . axis - base(t)``, with base values drifting by ``drift`` nT/day from
    ``t_ref``.  :meth:`base_values` gives the truth: HB, DB (deg), ZB or XB, YB, ZB (nT).
    """

    field: FieldModel
    orientation: str = "hez"
    azimuth_deg: float = 0.0
    base0: tuple[float, float, float] = (0.0, 0.0, 0.0)
    drift: float = 0.0
    t_ref: float = 0.0
    noise: float = 0.01
    seed: int = 3

    def axes(self) -> np.ndarray:
        if self.orientation == "xyz":
            return np.eye(3)
        a = math.radians(self.azimuth_deg)
        return np.array([[math.cos(a), math.sin(a), 0.0], [-math.sin(a), math.cos(a), 0.0],
                         [0.0, 0.0, 1.0]])  # fmt: skip

    def base(self, t: float | np.ndarray) -> np.ndarray:
        """Base of each component (nT), shape (3,) or (3, N)."""
        t = np.asarray(t, dtype=float)
        d = self.drift * (t - self.t_ref) / DAY
        b = np.asarray(self.base0, dtype=float)
        if self.orientation == "hez":
            return np.stack([b[0] + d, b[1] + 0 * d, b[2] + d])
        return np.stack([b[0] + d, b[1] + 0 * d, b[2] + d])

    def true_readings(self, t: float | np.ndarray) -> np.ndarray:
        """Noise-free readings (nT), shape (3,) or (3, N)."""
        return self.axes() @ self.field.vector(t) - self.base(t)

    def base_values(self, t: float) -> dict[str, float]:
        """True base values at ``t``: HEZ ``{"HB", "DB_deg", "ZB"}`` or XYZ ``{"XB","YB","ZB"}``."""
        b = self.base(float(t))
        if self.orientation == "hez":
            return {"HB": float(b[0]), "DB_deg": self.azimuth_deg % 360.0, "ZB": float(b[2])}
        return {"XB": float(b[0]), "YB": float(b[1]), "ZB": float(b[2])}

    @classmethod
    def for_field(cls, field: FieldModel, orientation: str, t_ref: float, **kw):
        """A variometer set up at ``t_ref``: HEZ turned to the rounded main-field D, base values
        the main-field components rounded down to 100 nT (readings of a few hundred nT)."""
        main = field.main
        if orientation == "hez":
            az = round(math.degrees(math.atan2(main[1], main[0])), 1)
            h = main[0] * math.cos(math.radians(az)) + main[1] * math.sin(math.radians(az))
            base = (math.floor(h / 100) * 100.0, 0.0, math.floor(main[2] / 100) * 100.0)
        else:
            az = 0.0
            base = tuple(math.floor(c / 100) * 100.0 for c in main)
        return cls(field, orientation, az, base, t_ref=t_ref, **kw)


class FluxgateLines:
    """Frames of the fluxgate electronics: one :class:`LineFormat` line per reading."""

    def __init__(self, physics: SimulatedFluxgate, line_format: LineFormat, status: str = "OK"):
        self.physics = physics
        self.line_format = line_format
        self.status = status

    def __call__(self, t: float) -> bytes:
        s = max(-99999.0, min(99999.0, self.physics.reading(t)))
        return encode_line(self.line_format, {"s": s}, self.status)


class VarioFrames:
    """LEMI-style frames: every ``VARIO_SAMPLES`` samples one frame, sent at its last sample."""

    def __init__(self, physics: VariometerPhysics, rate: float, tag: int = 1,
                 temperature: float = 21.0):  # fmt: skip
        self.physics = physics
        self.rate = float(rate)
        self.tag = tag
        self.temperature = temperature

    def __call__(self, t: float) -> bytes:
        k = int(round(t * self.rate))
        if (k + 1) % VARIO_SAMPLES:
            return b""
        k0 = k - VARIO_SAMPLES + 1
        times = np.arange(k0, k + 1) / self.rate
        vals = self.physics.true_readings(times).T  # (10, 3)
        vals = vals + _noise(self.physics.seed, k, 3 * VARIO_SAMPLES, self.physics.noise).reshape(
            VARIO_SAMPLES, 3
        )
        return encode_vario_frame(
            utc_from_timestamp(times[0]),
            vals.tolist(),
            tag=self.tag,
            interval=1.0 / self.rate,
            temperature=self.temperature,
        )


class ScalarLines:
    """GSM-90 lines: F at the scalar magnetometer's pillar (F at the DI pillar minus the pillar
    difference), its own clock ``clock_error`` s ahead of the host; error codes from faults."""

    def __init__(
        self,
        field: FieldModel,
        *,
        pillar_difference: float = 0.0,
        noise: float = 0.02,
        clock_error: float = 0.0,
        seed: int = 4,
        faults: SerialFaults | None = None,
    ):
        self.field = field
        self.pillar_difference = float(pillar_difference)
        self.noise = float(noise)
        self.clock_error = float(clock_error)
        self.seed = seed
        self.faults = faults

    def true_f(self, t: float) -> float:
        return self.field.at(t).F - self.pillar_difference

    def __call__(self, t: float) -> bytes:
        f = self.true_f(t) + float(_noise(self.seed, int(t * 10), 1, self.noise)[0])
        err = self.faults.take_error_code() if self.faults is not None else 0
        return encode_gsm90(utc_from_timestamp(t + self.clock_error), f, err)


class ModbusRegisters:
    """Registers of a Modbus variometer: the latest sample at ``rate`` Hz, with time and counter."""

    def __init__(self, physics: VariometerPhysics, register_map: RegisterMap, rate: float):
        self.physics = physics
        self.map = register_map
        self.rate = float(rate)
        self._cache: tuple[int, list[int]] | None = None
        names = [f.name for f in register_map.value_fields()]
        self.components = names[:3]

    def __call__(self, now: float) -> list[int]:
        k = int(math.floor(now * self.rate + 1e-9))
        if self._cache is not None and self._cache[0] == k:
            return self._cache[1]
        t = k / self.rate
        vals = self.physics.true_readings(t) + _noise(self.physics.seed, k, 3, self.physics.noise)
        values = dict(zip(self.components, (float(v) for v in vals), strict=False))
        if self.map.time_fields:
            s_name, ms_name = self.map.time_fields
            values[s_name] = float(int(t))
            values[ms_name] = float(int(round((t - int(t)) * 1000)) % 1000)
        if self.map.counter_field:
            values[self.map.counter_field] = float(k % 65536)
        regs = encode_registers(self.map, values)
        self._cache = (k, regs)
        return regs
