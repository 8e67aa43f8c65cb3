"""The reduce step of an evaluation: the field at each reading from the variometer and scalar data.

:func:`sample_series` interpolates the variometer at the readings and the reference time (and at
the scalar samples) once per evaluation; :func:`field_at_readings` turns those samples and the
current base values into F at every reading and the field changes dD, dI since the reference time
(exact, not linearised; docs/physics.md, "Reduction").  Pure functions of typed inputs; every
warning is returned, none collected as a side effect.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace

import numpy as np

from diflux.core.reduction import (
    BaseValues,
    field_from_variometer,
    field_magnitude,
    interpolate_samples,
    median_gap_limit,
)
from diflux.io.session import Session

#: s: F taken from scalar samples further than this from a reading is warned about
SCALAR_REACH = 300.0


@dataclass(frozen=True)
class SeriesAtReadings:
    """The variometer (nT, its orientation) at the readings ``vr`` (N, 3) and at the reference
    time ``v0`` (3,), and the scalar samples inside the variometer data with the variometer there
    (``scalar_f`` (M,) nT, ``scalar_comp`` (M, 3)); all None without variometer data."""

    orientation: str | None = None
    vr: np.ndarray | None = None
    v0: np.ndarray | None = None
    scalar_f: np.ndarray | None = None
    scalar_comp: np.ndarray | None = None
    warnings: tuple[str, ...] = ()

    @functools.cached_property
    def columns(self) -> np.ndarray:
        """The variometer's three components (3, M) at the readings, the reference time and the
        scalar samples, in that order (joined once: the reduction takes every magnitude in one
        call), each a contiguous row."""
        parts = [self.vr.T, self.v0[:, None]]
        if self.scalar_comp is not None:
            parts.append(self.scalar_comp.T)
        return np.concatenate(parts, axis=1)

    @functools.cached_property
    def second_squared(self) -> np.ndarray:
        """The square of the second component (nT^2) of :attr:`columns`, shape (M,): for HEZ the
        E component, whose square the magnitude needs whatever the base values."""
        return self.columns[1] * self.columns[1]


@dataclass(frozen=True)
class FieldAtReadings:
    """F (N,) nT at each reading and F0 at the reference time with its standard error (NaN when
    unknown); field changes since the reference time dD, dI (N,) rad (zero without variometer)."""

    F: np.ndarray
    F0: float
    F0_std: float
    dD: np.ndarray | float = 0.0
    dI: np.ndarray | float = 0.0
    warnings: tuple[str, ...] = ()


def sample_series(sess: Session) -> SeriesAtReadings:
    """Interpolate the session's variometer at the readings, the reference time and the scalar
    samples (vectorised).  Raises InputError naming a reading outside the data.

    A parsed session's arrays do not change, so the samples are kept with it: evaluating the same
    parsed session again (as the diagnosis and the face check do) interpolates only once, like
    variometer values inserted into the readings."""
    cached = sess.cache.get("series_at_readings")
    if cached is None:
        cached = sess.cache["series_at_readings"] = _sample_series(sess)
    return cached


def _sample_series(sess: Session) -> SeriesAtReadings:
    """The variometer at the readings, the reference time and the scalar samples inside its data,
    in one interpolation (a bad time is named as the reading, the reference time or the sample)."""
    var = sess.variometer
    if var is None:
        return SeriesAtReadings()
    n = sess.n
    inside = np.zeros(0, bool)
    warnings: tuple[str, ...] = ()
    if sess.scalar_t is not None:
        inside = (sess.scalar_t >= var.t[0] - 0.5) & (sess.scalar_t <= var.t[-1] + 0.5)
        if not inside.any():
            warnings = (
                "the scalar samples lie outside the variometer data: F is interpolated between "
                "them, not carried to the readings with the variometer",
            )
        elif not inside.all():
            warnings = (
                f"{int((~inside).sum())} scalar samples lie outside the variometer data and were not used",
            )
    where = np.flatnonzero(inside)

    def name(i: int) -> str:
        if i < n:
            return f"reading {i}" + (f" ({sess.labels[i]})" if sess.labels[i] else "")
        if i == n:
            return "reference time"
        return f"reading {i - n - 1} (scalar sample {where[i - n - 1]})"

    times = np.concatenate([sess.t, [sess.reference_time], sess.scalar_t[inside] if where.size else []])
    max_gap = var.max_gap if var.max_gap is not None else median_gap_limit(var.t)
    comp = interpolate_samples(var.t, var.comp, times, max_gap, sess.source, names=name)
    vr, v0 = comp[:n], comp[n]
    if not where.size:
        return SeriesAtReadings(var.orientation, vr, v0, warnings=warnings)
    return SeriesAtReadings(var.orientation, vr, v0, sess.scalar_f[inside], comp[n + 1 :], warnings)


def _magnitude_change(orientation: str, cols: np.ndarray, D: float, I: float) -> np.ndarray:  # noqa: E741
    """The change of |B| (nT) from the variometer ``cols`` (3, M) before base values are known (the
    first solve): first order along the field direction (D, I rad)."""
    if orientation == "HEZ":
        return math.cos(I) * cols[0] + math.sin(I) * cols[2]
    horizontal = cols[0] * math.cos(D) + cols[1] * math.sin(D)
    return math.cos(I) * horizontal + math.sin(I) * cols[2]


def field_at_readings(
    sess: Session,
    series: SeriesAtReadings,
    *,
    bv: BaseValues | None,
    D: float,
    I: float,  # noqa: E741
) -> FieldAtReadings:
    """F at the readings and the reference time incl. the pillar difference, and with base values
    ``bv`` the field changes dD, dI (rad) since the reference time.  ``D``, ``I`` (rad): the field
    direction for the first-order F change before base values are known.

    With variometer data the scalar (or constant) F is carried to each time by the change of the
    field's magnitude seen by the variometer; without, the scalar series is interpolated."""
    if series.vr is None or bv is None:
        return _field(sess, series, None, D, I)
    # the exact magnitude at the readings, the reference time and the (many) scalar samples, the
    # exact direction at the readings and the reference time only
    e2 = series.second_squared if bv.orientation == "HEZ" else None
    n = series.vr.shape[0]
    D_r, I_r, _ = field_from_variometer(bv, series.columns[:, : n + 1].T)
    changes = (D_r[:n] - D_r[n], I_r[:n] - I_r[n])
    return _field(sess, series, field_magnitude(bv, series.columns, e2), D, I, changes)


def _field(
    sess: Session,
    series: SeriesAtReadings,
    magnitude: np.ndarray | None,
    D: float,
    I: float,  # noqa: E741
    changes: tuple[np.ndarray, np.ndarray] | None = None,
) -> FieldAtReadings:
    """F, and the field changes ``changes`` (dD, dI (N,) rad; None: zero) attached: interpolated
    from the scalar samples without a variometer (or without scalar samples inside its data), else
    the scalar (or constant) F carried to each reading by the variometer's change of |B|:
    ``magnitude`` (M,) nT the exact |B| at the stacked times (:attr:`SeriesAtReadings.columns`)
    from the base values, or None before they are known (first order along (D, I) rad)."""
    if series.vr is None or (series.scalar_f is None and sess.scalar_t is not None):
        fld = _field_without_variometer(sess)
        return fld if changes is None else replace(fld, dD=changes[0], dI=changes[1])
    dfp = sess.pillar_difference
    n = series.vr.shape[0]
    # one magnitude for the readings, the reference time and the scalar samples together
    if magnitude is None:
        m_all = _magnitude_change(series.orientation, series.columns, D, I)
    else:
        m_all = magnitude
    m_read, m_ref = m_all[:n], float(m_all[n])
    if series.scalar_f is not None:
        # F at the reference time from every scalar sample, then carried to the readings
        at_ref = series.scalar_f - m_all[n + 1 :]
        mean = float(np.add.reduce(at_ref)) / at_ref.size
        F0 = mean + m_ref + dfp
        at_ref -= mean  # the deviations from the mean, in place
        F0_std = (
            math.sqrt(float(at_ref @ at_ref) / (at_ref.size - 1) / at_ref.size)
            if at_ref.size > 1
            else math.nan
        )
    else:
        F0, F0_std = sess.field_f + dfp, math.nan
    if changes is None:
        return FieldAtReadings(F0 + (m_read - m_ref), F0, F0_std)
    return FieldAtReadings(F0 + (m_read - m_ref), F0, F0_std, changes[0], changes[1])


def _field_without_variometer(sess: Session) -> FieldAtReadings:
    """F from the scalar samples (interpolated) or the constant F; the field's direction fixed."""
    dfp = sess.pillar_difference
    if sess.scalar_t is None:
        return FieldAtReadings(np.full(sess.n, sess.field_f + dfp), sess.field_f + dfp, math.nan)
    ts, fs = sess.scalar_t, sess.scalar_f
    F = np.full(sess.n, fs[0]) if ts.size == 1 else np.interp(sess.t, ts, fs)
    warnings: tuple[str, ...] = ()
    if np.any((sess.t < ts[0] - SCALAR_REACH) | (sess.t > ts[-1] + SCALAR_REACH)):
        warnings = ("F is taken from scalar samples more than 5 min outside some readings",)
    F0 = float(np.interp(sess.reference_time, ts, fs))
    return FieldAtReadings(F + dfp, F0 + dfp, math.nan, warnings=warnings)
