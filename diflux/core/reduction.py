"""Reduction for field changes (docs/physics.md, "Reduction") and base values (seed 3.1.6).

Pure numpy.  Times in seconds (any common origin), angles in radians, field values in nT.
Variometer components are ``comp`` of shape (M, 3): (h, e, z) for HEZ, (x, y, z) for XYZ.
The field at each reading is evaluated exactly from the variometer and the current base values
(no linearisation); base values depend on the solution, so the caller iterates.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from diflux.core.time import format_iso
from diflux.errors import InputError


def interpolate_samples(
    t_s: np.ndarray,
    values: np.ndarray,
    t: np.ndarray,
    max_gap: float | None = None,
    source: str = "session",
    what: str = "variometer",
    labels: Sequence[str] | Callable[[int], str] | None = None,
    *,
    names: Callable[[int], str] | None = None,
) -> np.ndarray:
    """Linear interpolation of samples ``values`` (M, K) at ``t_s`` (M,) to times ``t`` (N,).

    Vectorised (``searchsorted`` + ``np.interp``).  A time within 0.5 s of a sample takes that
    sample.  Raises :class:`InputError` naming the first bad time (reading ``i`` with its label
    from ``labels``, a sequence or a function of ``i``; the reference time without) when it lies
    outside the samples or inside a gap longer than ``max_gap`` seconds (default: 5 median sample
    intervals, at least 10 s).  ``names``, when given, names time ``i`` in messages instead.
    """
    t_s = np.asarray(t_s, dtype=float)
    values = np.asarray(values, dtype=float)
    t = np.asarray(t, dtype=float)
    m = t_s.size
    tol = 0.5
    idx = np.searchsorted(t_s, t)
    near = np.minimum(idx, m - 1)
    prev = np.maximum(idx - 1, 0)
    hit_near = np.abs(t_s[near] - t) <= tol
    hit_prev = np.abs(t_s[prev] - t) <= tol
    exact = hit_near | hit_prev
    if max_gap is None:
        max_gap = median_gap_limit(t_s)
    bad = ~exact & ((idx == 0) | (idx == m) | (t_s[near] - t_s[prev] > max_gap))
    if bad.any():
        i = int(np.argmax(bad))
        _raise_first(t_s, t, idx, i, max_gap, source, what, names(i) if names else _name(i, labels))
    out = np.empty((t.size, values.shape[1]))
    for k in range(values.shape[1]):
        out[:, k] = np.interp(t, t_s, values[:, k])
    # exact hits: snap to the nearest sample (the earlier one wins a tie, as it did sample by sample)
    out[hit_near] = values[near[hit_near]]
    out[hit_prev] = values[prev[hit_prev]]
    return out


def _name(i: int, labels: Sequence[str] | Callable[[int], str] | None) -> str:
    """How messages name time ``i``: reading i with its label, or the reference time."""
    if labels is None:
        return "reference time"
    label = labels(i) if callable(labels) else labels[i]
    return f"reading {i}" + (f" ({label})" if label else "")


def median_gap_limit(t_s: np.ndarray) -> float:
    """Default longest gap (s) interpolated over: 5 median sample intervals, at least 10 s."""
    med = float(np.median(np.diff(t_s))) if t_s.size > 1 else 0.0
    return max(5.0 * med, 10.0)


def _raise_first(
    t_s: np.ndarray,
    t: np.ndarray,
    idx: np.ndarray,
    i: int,
    max_gap: float,
    source: str,
    what: str,
    name: str,
) -> None:
    """Raise the :class:`InputError` of time ``t[i]`` (called ``name``): outside the samples, or
    in a gap."""
    j = int(idx[i])
    when = format_iso(float(t[i]))
    if j == 0 or j == t_s.size:
        raise InputError(
            f"{when} lies outside the {what} data ({format_iso(t_s[0])} .. "
            f"{format_iso(t_s[-1])}); add data covering the whole measurement",
            source=source,
            where=name,
        )
    gap = t_s[j] - t_s[j - 1]
    raise InputError(
        f"{when} falls in a gap of {gap:.0f} s in the {what} data "
        f"({format_iso(t_s[j - 1])} .. {format_iso(t_s[j])}, longer than {max_gap:.0f} s)",
        source=source,
        where=name,
    )


@dataclass(frozen=True)
class BaseValues:
    """Base values: HEZ -> (HB nT, DB rad, ZB nT); XYZ -> (XB, YB, ZB) nT."""

    orientation: str
    values: tuple[float, float, float]


def absolute_vector(D: float, I: float, F: float) -> tuple[float, float, float]:  # noqa: E741
    """(X, Y, Z) in nT of the field with declination D, inclination I (rad) and intensity F (nT)."""
    H = F * math.cos(I)
    return H * math.cos(D), H * math.sin(D), F * math.sin(I)


def base_values(orientation: str, D: float, I: float, F: float, v0: np.ndarray) -> BaseValues:  # noqa: E741
    """Base values at the reference time from the absolute D, I (rad), F (nT) and the variometer
    reading ``v0`` (3,) at that time (seed 3.1.6; docs/physics.md, "Base values")."""
    X, Y, Z = absolute_vector(D, I, F)
    if orientation == "HEZ":
        h0, e0, z0 = map(float, v0)
        H = math.hypot(X, Y)
        hb = math.sqrt(max(H * H - e0 * e0, 0.0)) - h0
        db = D - math.atan2(e0, hb + h0)
        return BaseValues("HEZ", (hb, float(db), Z - z0))
    x0, y0, z0 = map(float, v0)
    return BaseValues("XYZ", (float(X - x0), float(Y - y0), float(Z - z0)))


def field_from_variometer(bv: BaseValues, comp: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Absolute (D, I, |B|) per sample, shape (N,) each, from variometer ``comp`` (N, 3) and base
    values ``bv`` (exact, not linearised)."""
    comp = np.atleast_2d(comp)
    if bv.orientation == "HEZ":
        hb, db, zb = bv.values
        hh = hb + comp[:, 0]
        e = comp[:, 1]
        H = np.hypot(hh, e)
        D = db + np.arctan2(e, hh)
        Z = zb + comp[:, 2]
    else:
        xb, yb, zb = bv.values
        X = xb + comp[:, 0]
        Y = yb + comp[:, 1]
        H = np.hypot(X, Y)
        D = np.arctan2(Y, X)
        Z = zb + comp[:, 2]
    return D, np.arctan2(Z, H), np.hypot(H, Z)


def field_magnitude(bv: BaseValues, cols: np.ndarray, e_squared: np.ndarray | None = None) -> np.ndarray:
    """|B| (nT) per sample, shape (N,), from the variometer's components ``cols`` (3, N) and base
    values ``bv`` (the third output of :func:`field_from_variometer`, without the angles).  Made for
    long series (thousands of scalar samples): contiguous rows, arithmetic in place, and for HEZ
    the squared E component ``e_squared`` (N,), which does not depend on the base values, if known."""
    if bv.orientation == "HEZ":
        hb, _, zb = bv.values
        a = cols[0] + hb
        b2 = cols[1] * cols[1] if e_squared is None else e_squared
    else:
        xb, yb, zb = bv.values
        a = cols[0] + xb
        b = cols[1] + yb
        b2 = b * b
    c = cols[2] + zb
    a *= a
    c *= c
    a += b2
    a += c
    return np.sqrt(a, out=a)


def base_value_jacobian(orientation: str, D: float, I: float, F: float, v0: np.ndarray) -> np.ndarray:  # noqa: E741
    """d(base values)/d(D, I, F), shape (3, 3), of :func:`base_values` (analytic; rad and nT).

    HEZ: with ``H = F cos I`` and ``R = sqrt(H^2 - e0^2)``, ``HB = R - h0`` and
    ``DB = D - asin(e0 / H)`` change with H by ``H / R`` and ``e0 / (H R)``; ``ZB`` follows Z.
    """
    cI, sI, cD, sD = math.cos(I), math.sin(I), math.cos(D), math.sin(D)
    dZ = (0.0, F * cI, sI)
    if orientation != "HEZ":
        dX = (-F * cI * sD, -F * sI * cD, cI * cD)
        dY = (F * cI * cD, -F * sI * sD, cI * sD)
        return np.array([dX, dY, dZ])
    e0 = float(v0[1])
    H = F * cI
    R2 = H * H - e0 * e0
    dH = np.array([0.0, -F * sI, cI])
    if R2 <= 0.0:  # |e0| >= H (no physical solution): base_values clamps HB there, flat in H
        return np.array([0.0 * dH, np.array([1.0, 0.0, 0.0]), dZ])
    R = math.sqrt(R2)
    return np.array([H / R * dH, np.array([1.0, 0.0, 0.0]) + e0 / (H * R) * dH, dZ])
