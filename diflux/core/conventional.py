"""The conventional DI formulas (seed eq. 1, 2; eq. 2 corrected) as a cross-check.

Applies when a set has the eight conventional positions: four horizontal readings near E/W (two
per face) and four in the magnetic meridian (north/south, up/down).  Each reading gives its own
D or I from the model without collimation; the means over the four cancel delta, eps and S_off.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from diflux.core.solver import Problem, SolveResult

_TOL = math.radians(2.0)
#: nT: readings with a larger |S| are not null readings (e.g. a scale-value test)
NULL_READING_LIMIT = 30.0
_SIN_ONE_DEGREE = math.sin(math.radians(1.0))


@dataclass(frozen=True)
class Conventional:
    """Conventional D and I (deg), the readings behind each, and the differences to the general
    solution (arcmin)."""

    D: float
    I: float  # noqa: E741
    n_declination: int
    n_inclination: int
    D_minus_general_arcmin: float
    I_minus_general_arcmin: float

    def as_dict(self) -> dict[str, float | int]:
        return asdict(self)


def _class_codes(first: np.ndarray, second: np.ndarray) -> np.ndarray:
    """Class of each reading (0-3) from two booleans (N,): east/west x face, or north/south x face."""
    return 2 * first.astype(np.intp) + second


def _inclination_each(
    problem: Problem, F: np.ndarray, I0: float, north: np.ndarray, i: np.ndarray
) -> np.ndarray:  # noqa: N803
    """I (rad) from each meridian reading ``i`` (indices) alone, the branch nearest the solution's."""
    xi, dI = problem.xi[i], problem.dI[i]
    q = np.minimum(np.maximum(problem.s[i] / (problem.c * F[i]), -1.0), 1.0)
    asq = np.arcsin(q)
    # north: S/cF = sin(xi - I); south: S/cF = -sin(xi + I)
    n = north[i]
    c1 = np.where(n, xi - asq, -xi - asq)
    c2 = np.where(n, xi - math.pi + asq, -xi + math.pi + asq)
    Ii = I0 + dI
    w1 = (c1 - Ii + math.pi) % (2 * math.pi) - math.pi
    w2 = (c2 - Ii + math.pi) % (2 * math.pi) - math.pi
    return I0 + np.where(np.abs(w1) <= np.abs(w2), w1, w2)


def _declination_each(
    problem: Problem, F: np.ndarray, I0: float, az: np.ndarray, dphi: np.ndarray, d: np.ndarray
) -> np.ndarray:  # noqa: N803
    """D (rad) from each horizontal reading ``d`` (indices) alone: S = c H sin(xi) cos(D - phi),
    D - phi near +-90 deg."""
    H = F[d] * np.cos(I0 + problem.dI[d])
    with np.errstate(divide="ignore", invalid="ignore"):
        q = np.minimum(np.maximum(problem.s[d] / (problem.c * H * np.sin(problem.xi[d])), -1.0), 1.0)
    return az[d] + np.copysign(np.arccos(q), dphi[d]) - problem.dD[d]


def cross_check(problem: Problem, res: SolveResult, F: np.ndarray) -> Conventional | None:
    """Conventional D and I (degrees) and their differences to the general solution, or None.

    Readings are grouped into the conventional classes (D: east/west x face; I: north/south x
    up/down); each class is averaged first, then the classes, so that a repeated or extra
    reading does not unbalance the faces.  Readings with |S| above 30 nT (a scale-value test
    reading, say) are not null readings and are left out.
    """
    D0, I0 = float(res.p[0]), float(res.p[1])
    az = problem.azimuth(D0, I0)
    xi = problem.xi
    ok = res.used & (np.abs(problem.s) < NULL_READING_LIMIT)
    horiz = ok & (np.abs(np.cos(xi)) < _SIN_ONE_DEGREE)
    # meridian readings: telescope azimuth within 2 deg of magnetic north or south
    dphi = (D0 + problem.dD - az + math.pi) % (2 * math.pi) - math.pi
    adphi = np.abs(dphi)
    north = adphi < _TOL
    merid = ok & (north | (np.abs(adphi - math.pi) < _TOL)) & ~horiz
    face = np.sin(xi) > 0
    d, i = horiz.nonzero()[0], merid.nonzero()[0]
    d_class, i_class = _class_codes(dphi > 0, face)[d], _class_codes(north, face)[i]
    d_count, i_count = np.bincount(d_class, minlength=4), np.bincount(i_class, minlength=4)
    if not (d_count.all() and i_count.all()):
        return None
    d_each = _declination_each(problem, F, I0, az, dphi, d)
    i_each = _inclination_each(problem, F, I0, north, i)
    # each class averaged first (circular mean for D), then the four classes
    d_mean = np.arctan2(np.bincount(d_class, np.sin(d_each), 4), np.bincount(d_class, np.cos(d_each), 4))
    Dc = math.atan2(float(np.add.reduce(np.sin(d_mean))), float(np.add.reduce(np.cos(d_mean))))
    Ic = float(np.add.reduce(np.bincount(i_class, i_each, 4) / i_count)) / 4.0
    return Conventional(
        D=math.degrees(Dc),
        I=math.degrees(Ic),
        n_declination=len(d),
        n_inclination=len(i),
        D_minus_general_arcmin=math.degrees((Dc - D0 + math.pi) % (2 * math.pi) - math.pi) * 60,
        I_minus_general_arcmin=math.degrees(Ic - I0) * 60,
    )
