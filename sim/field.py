"""Seeded field model shared by all simulated instruments (physics only, no I/O).

The field at the station is a main field (IGRF via ppigrf at the station coordinates, or a
configured D, I, F) plus

* a daily variation: a smooth Sq-like curve of tens of nT in X, Y, Z, a function of local time,
* small fluctuations: a sum of seeded random sinusoids (periods 20 s .. 30 min), continuous and
  reproducible, so the truth is known at *any* time,
* optionally a disturbed mode: larger sinusoids with periods of minutes, giving changes of tens
  of nT per minute.

Everything is a deterministic function of time and seed: ``field_at(t)`` is the truth that the
simulated fluxgate, variometer and scalar magnetometer all sample (each adding its own white
noise).  Units: nT, angles in radians unless the name ends in ``_deg``; ``t`` is POSIX seconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from datetime import UTC, datetime

import numpy as np


@dataclass(frozen=True)
class FieldState:
    """The true field at one time: NED components (nT), D and I (rad), F (nT)."""

    t: float
    x: float
    y: float
    z: float

    @property
    def F(self) -> float:  # noqa: N802
        return math.sqrt(self.x**2 + self.y**2 + self.z**2)

    @property
    def H(self) -> float:  # noqa: N802
        return math.hypot(self.x, self.y)

    @property
    def D(self) -> float:  # noqa: N802
        return math.atan2(self.y, self.x)

    @property
    def I(self) -> float:  # noqa: N802, E743
        return math.atan2(self.z, self.H)

    @property
    def D_deg(self) -> float:  # noqa: N802
        return math.degrees(self.D)

    @property
    def I_deg(self) -> float:  # noqa: N802
        return math.degrees(self.I)


def igrf_main_field(lat: float, lon: float, elevation_m: float, when: datetime) -> np.ndarray:
    """IGRF main field (X north, Y east, Z down) in nT at a geodetic position and date."""
    import ppigrf

    be, bn, bu = ppigrf.igrf(lon, lat, elevation_m / 1000.0, when.replace(tzinfo=None))
    return np.array([float(np.ravel(bn)[0]), float(np.ravel(be)[0]), -float(np.ravel(bu)[0])])


def main_field_from_dif(D_deg: float, I_deg: float, F: float) -> np.ndarray:  # noqa: N803
    """NED vector (nT) of a field given as D, I (degrees) and F (nT)."""
    D, I = math.radians(D_deg), math.radians(I_deg)  # noqa: N806, E741
    return F * np.array([math.cos(I) * math.cos(D), math.cos(I) * math.sin(D), math.sin(I)])


class FieldModel:
    """Deterministic, seeded field: ``FieldModel(main_ned, seed=..., longitude=..., ...)``.

    ``main_ned``: main field (nT, NED).  ``daily_amplitude`` (nT) scales the Sq curve,
    ``fluctuation`` (nT rms per component) the quiet fluctuations, ``disturbed`` switches on
    storm-like variation with ``disturbance_amplitude`` (nT) at periods of 2-15 minutes.
    """

    def __init__(
        self,
        main_ned: np.ndarray,
        *,
        seed: int = 1,
        longitude: float = 0.0,
        daily_amplitude: float = 30.0,
        fluctuation: float = 1.0,
        disturbed: bool = False,
        disturbance_amplitude: float = 60.0,
        n_waves: int = 12,
    ):
        self.main = np.asarray(main_ned, dtype=float).reshape(3)
        self.seed = int(seed)
        self.longitude = float(longitude)
        self.daily_amplitude = float(daily_amplitude)
        self.fluctuation = float(fluctuation)
        self.disturbed = bool(disturbed)
        self.disturbance_amplitude = float(disturbance_amplitude)
        rng = np.random.default_rng(self.seed)
        # quiet fluctuations: periods 20 s .. 30 min, random phases, per component
        self._q_omega = 2 * np.pi / rng.uniform(20.0, 1800.0, size=(3, n_waves))
        self._q_phase = rng.uniform(0, 2 * np.pi, size=(3, n_waves))
        amp = rng.rayleigh(1.0, size=(3, n_waves))
        self._q_amp = amp * self.fluctuation * math.sqrt(2.0 / n_waves) / math.sqrt(2.0)
        # disturbance: periods 2 .. 15 min
        self._d_omega = 2 * np.pi / rng.uniform(120.0, 900.0, size=(3, 6))
        self._d_phase = rng.uniform(0, 2 * np.pi, size=(3, 6))
        self._d_amp = rng.uniform(0.3, 1.0, size=(3, 6)) * self.disturbance_amplitude / 3.0
        # Sq shape per component (relative amplitudes and phases of 24/12/8 h harmonics)
        self._sq = rng.uniform(0.6, 1.0, size=(3, 3)) * np.array([1.0, 0.5, 0.25])
        self._sq_phase = rng.uniform(-0.3, 0.3, size=(3, 3)) + np.array([[0.0], [1.2], [2.4]])

    def variation(self, t: float | np.ndarray) -> np.ndarray:
        """Field minus main field (nT, NED) at POSIX time(s) ``t``; shape (3,) or (3, N)."""
        t = np.asarray(t, dtype=float)
        tt = t[..., None]  # (..., 1)
        local_h = (t / 3600.0 + self.longitude / 15.0) % 24.0
        w = 2 * np.pi * local_h / 24.0
        out = []
        for k in range(3):
            sq = sum(self._sq[k, n] * np.cos((n + 1) * (w - np.pi) + self._sq_phase[k, n]) for n in range(3))
            v = self.daily_amplitude * sq
            v = v + np.sum(self._q_amp[k] * np.sin(self._q_omega[k] * tt + self._q_phase[k]), -1)
            if self.disturbed:
                v = v + np.sum(self._d_amp[k] * np.sin(self._d_omega[k] * tt + self._d_phase[k]), -1)
            out.append(v)
        return np.stack(out)

    def vector(self, t: float | np.ndarray) -> np.ndarray:
        """Full field (nT, NED) at time(s) ``t``; shape (3,) or (3, N)."""
        v = self.variation(t)
        return v + (self.main[:, None] if v.ndim == 2 else self.main)

    def at(self, t: float) -> FieldState:
        """The true field at POSIX time ``t``."""
        x, y, z = (float(c) for c in self.vector(float(t)))
        return FieldState(float(t), x, y, z)


def utc(t: float) -> datetime:
    return datetime.fromtimestamp(t, UTC)
