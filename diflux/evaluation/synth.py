"""Synthetic DI sets with known truth, made by diflux's own instrument model.

Used by the tests, the benchmarks and the bundled example.  Angles are in **degrees** in the
public functions here (they produce session files); field values in nT.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from diflux.core.model import fluxgate_reading, zero_positions
from diflux.core.time import format_iso
from diflux.io.session import FORMAT

SCHEMES = ("new", "conventional", "random")


@dataclass
class Truth:
    """True field at the reference time and instrument parameters (degrees, nT)."""

    D: float = 4.3
    I: float = 64.4  # noqa: E741
    F: float = 48600.0
    delta: float = 0.0
    epsilon: float = 0.0
    s_offset: float = 0.0
    sensor_sign: int = 1
    HB: float = 21000.0  # HEZ base values of the synthetic variometer (nT, deg, nT)
    DB: float = 4.2
    ZB: float = 43000.0
    variation: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        return asdict(self)


def default_alpha(I_deg: float) -> float:  # noqa: N803
    """A tilt (deg) for the 'adjust S horizontally' scheme: well below 90 - |I|, at most 20."""
    return float(np.clip(0.6 * (90.0 - abs(I_deg)), 2.0, 20.0))


def scheme_positions(scheme: str, I_deg: float, rng: np.random.Generator, n_random: int = 12):  # noqa: N803
    """Vertical readings xi (deg) and the wanted side of each zero, per scheme.

    Returns a list of (xi_deg, side, meridian_hz) where side is 0/1 (which of the two zero
    azimuths) and meridian_hz is None or 0/180 for conventional inclination readings.
    """
    if scheme == "new":
        a = default_alpha(I_deg)
        xs = [90, 270, 270, 90, 90 - a, 270 - a, 90 - a, 270 - a, 90 + a, 270 + a, 90 + a, 270 + a]
        sides = [0, 0, 1, 1, 0, 0, 1, 1, 0, 0, 1, 1]
        return [(x, s_, None) for x, s_ in zip(xs, sides, strict=True)]
    if scheme == "conventional":
        out = [(90, 0, None), (270, 0, None), (90, 1, None), (270, 1, None)]
        # inclination: telescope in the magnetic meridian, N up/down, S up/down
        return out + [("I", 0, 0.0), ("I", 1, 0.0), ("I", 0, 180.0), ("I", 1, 180.0)]
    if scheme == "random":
        pos = []
        limit = max(5.0, 90.0 - abs(I_deg) - 3.0)
        for k in range(n_random):
            face = 90.0 if k % 2 == 0 else 270.0
            x = face + float(rng.uniform(-limit, limit))
            pos.append((x, int(rng.integers(0, 2)), None))
        return pos
    raise ValueError(f"unknown scheme {scheme!r} (use one of {', '.join(SCHEMES)})")


def simulate_readings(
    truth: Truth,
    scheme: str = "new",
    rng: np.random.Generator | None = None,
    noise: float = 0.5,
    setting: float = 3.0,
    repeat: int = 1,
    dD: np.ndarray | None = None,
    dI: np.ndarray | None = None,
    F: np.ndarray | float | None = None,
    scale: float = 1.0,
) -> dict[str, np.ndarray]:
    """Readings of one DI set with a simulated observer.

    The observer turns to near the zero of S (azimuth error of ``setting`` nT equivalent) at each
    scheme position; S is then the model value plus Gaussian ``noise`` (nT).  ``dD``/``dI`` (rad)
    and ``F`` (nT) per reading, when given, are the field at each reading; ``scale`` is the
    fluxgate's true scale factor (S = scale c F (...) + S_off, nominal 1).  Returns arrays (deg,
    nT): ``phi`` geographic azimuth (relative to the meridian where ``meridian``), ``xi``, ``s``,
    ``meridian`` (bool) and ``label``.
    """
    rng = rng or np.random.default_rng()
    pos = scheme_positions(scheme, truth.I, rng) * repeat
    n = len(pos)
    dD = np.zeros(n) if dD is None else np.asarray(dD)
    dI = np.zeros(n) if dI is None else np.asarray(dI)
    Fv = np.broadcast_to(np.asarray(truth.F if F is None else F, dtype=float), (n,))
    D0, I0 = np.radians(truth.D), np.radians(truth.I)
    de, ep = np.radians(truth.delta), np.radians(truth.epsilon)
    c = truth.sensor_sign
    phi = np.empty(n)
    xi = np.empty(n)
    mer = np.zeros(n, bool)
    labels = []
    for k, (x, side, mhz) in enumerate(pos):
        Dk, Ik = D0 + dD[k], I0 + dI[k]
        if mhz is None:
            z = zero_positions(Dk, Ik, np.radians(x), de, ep, truth.s_offset, c, Fv[k])
            if z.size == 0:
                raise ValueError(f"no zero of S at xi = {x} deg for I = {truth.I} deg")
            ph = z[side] + rng.normal(0.0, setting) / (Fv[k] * np.cos(Ik))
            phi[k], xi[k] = np.degrees(ph), x
            labels.append(f"P{k + 1}")
        else:
            # meridian: find the zenith distance of the zero in the plane phi = D (+180)
            mer[k] = True
            phi[k] = mhz
            az = Dk + np.radians(mhz)  # telescope set to the reduced meridian
            xs = np.radians(np.linspace(1, 359, 7200))
            sv = fluxgate_reading(Dk, Ik, Fv[k], az, xs, de, ep, truth.s_offset, c)
            roots = np.nonzero(np.sign(sv[:-1]) != np.sign(sv[1:]))[0]
            j = roots[side % len(roots)]
            a0, a1 = xs[j], xs[j + 1]
            for _ in range(50):  # bisection to the zero
                m = 0.5 * (a0 + a1)
                fm = fluxgate_reading(Dk, Ik, Fv[k], az, m, de, ep, truth.s_offset, c)
                f0 = fluxgate_reading(Dk, Ik, Fv[k], az, a0, de, ep, truth.s_offset, c)
                a0, a1 = (a0, m) if np.sign(fm) != np.sign(f0) else (m, a1)
            xi[k] = np.degrees(0.5 * (a0 + a1)) + rng.normal(0.0, setting) / Fv[k] * 57.2958
            labels.append(("N" if mhz == 0 else "S") + ("up" if xi[k] < 180 else "down"))
    az_true = np.radians(phi) + mer * D0
    s = fluxgate_reading(D0 + dD, I0 + dI, Fv, az_true, np.radians(xi), de, ep, truth.s_offset, c)
    s = (s - truth.s_offset) * scale + truth.s_offset + rng.normal(0.0, noise, n)
    return {
        "phi": phi % 360.0,
        "xi": xi % 360.0,
        "s": s,
        "meridian": mer,
        "label": np.array(labels),
    }


def random_truth(rng: np.random.Generator, abs_I_max: float = 85.0) -> Truth:  # noqa: N803
    """A random field and instrument: |I| in [0, abs_I_max], collimation up to 5', offset to 50 nT."""
    return Truth(
        D=float(rng.uniform(-30, 30)),
        I=float(rng.uniform(-abs_I_max, abs_I_max)),
        F=float(rng.uniform(25000, 65000)),
        delta=float(rng.uniform(-5, 5)) / 60.0,
        epsilon=float(rng.uniform(-5, 5)) / 60.0,
        s_offset=float(rng.uniform(-50, 50)),
        sensor_sign=int(rng.choice([-1, 1])),
    )


@dataclass(frozen=True)
class _FieldModel:
    """The true field of a simulated session: ``B0`` (3,) nT (NED) at ``start`` plus smooth
    sinusoidal changes of amplitude ``variation`` nT, phases ``ph`` and periods ``per`` (s)."""

    B0: np.ndarray
    variation: float
    start: float
    ph: np.ndarray
    per: np.ndarray

    def at(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """D, I (rad), F (nT) and B (..., 3) nT at times ``t`` (s)."""
        t = np.asarray(t, dtype=float)
        dB = self.variation * np.sin(2 * np.pi * (t[..., None] - self.start) / self.per + self.ph)
        B = self.B0 + dB - self.variation * np.sin(self.ph)  # zero change at the reference time
        H = np.hypot(B[..., 0], B[..., 1])
        return np.arctan2(B[..., 1], B[..., 0]), np.arctan2(B[..., 2], H), np.linalg.norm(B, axis=-1), B


def _reading_rows(t_read: np.ndarray, hz: np.ndarray, r: dict[str, np.ndarray]) -> list[dict]:
    """The session's reading mappings (deg, nT, ISO times) of simulated readings ``r``."""
    rows = []
    for k in range(len(t_read)):
        row = {
            "time": format_iso(t_read[k]),
            "hz": round(float(hz[k]), 6),
            "v": round(float(r["xi"][k]), 6),
            "s": round(float(r["s"][k]), 2),
            "label": str(r["label"][k]),
        }
        if r["meridian"][k]:
            row["meridian"] = True
        rows.append(row)
    return rows


def _variometer_block(
    truth: Truth, field, t_var: np.ndarray, t0: float, B0: np.ndarray, orientation: str
) -> dict:
    """The ``variometer`` mapping of 1-s samples of the true field ``field`` (D, I, F, B at
    ``t_var``), with base values chosen so that the ordinates are small; sets the truth's base
    values (HB nT, DB deg, ZB nT for HEZ; XB, YB, ZB nT for XYZ) consistent at ``t0``."""
    Dv, _, _, Bv = field
    D0 = np.radians(truth.D)
    H0 = float(np.hypot(B0[0], B0[1]))
    j0 = int(np.argmin(np.abs(t_var - t0)))
    truth.ZB = float(np.copysign(truth.ZB, B0[2]))  # keep the ordinates small for I < 0 too
    if orientation == "HEZ":
        H = np.hypot(Bv[:, 0], Bv[:, 1])
        db = np.radians(truth.DB)
        comps = {"h": H * np.cos(Dv - db) - truth.HB, "e": H * np.sin(Dv - db), "z": Bv[:, 2] - truth.ZB}
        # base values consistent with the truth at the reference time
        e0, h0 = comps["e"][j0], comps["h"][j0]
        truth.HB = float(np.sqrt(H0**2 - e0**2) - h0)
        truth.DB = float(np.degrees(D0 - np.arctan2(e0, truth.HB + h0)))
    else:
        # small ordinates for I < 0 too (a fixed +43000 nT made z beyond -100000 nT at the south)
        truth.HB, truth.DB, truth.ZB = 20000.0, 1500.0, float(np.copysign(43000.0, B0[2]))
        comps = {"x": Bv[:, 0] - truth.HB, "y": Bv[:, 1] - truth.DB, "z": Bv[:, 2] - truth.ZB}
    truth.ZB = float(B0[2] - comps["z"][j0])
    keys = list(comps)
    return {
        "orientation": orientation,
        "samples": [
            {"time": format_iso(tt), **{k: round(float(comps[k][j]), 3) for k in keys}}
            for j, tt in enumerate(t_var)
        ],
    }


def simulate_session(
    truth: Truth | None = None,
    scheme: str = "new",
    seed: int | None = 0,
    noise: float = 0.5,
    variation: float = 0.0,
    start: float = 1535528520.0,
    interval: float = 60.0,
    mark_azimuth: float = 180.1372,
    mark_left: float = 155.8175,
    station: str | dict = "WIC",
    scalar: bool = True,
    with_variometer: bool = True,
    repeat: int = 1,
    orientation: str = "HEZ",
    setting: float = 3.0,
    scale: float = 1.0,
) -> tuple[dict, Truth]:
    """A complete session mapping (the session format of :mod:`diflux.io.tags`) with known truth.

    ``variation`` (nT) is the amplitude of smooth field changes during the set; the variometer
    (``orientation`` HEZ or XYZ, 1-s samples) and the scalar magnetometer see them, the readings are
    made with them.  For XYZ the truth's (HB, DB, ZB) hold the base values (XB, YB, ZB) in nT.
    Returns ``(session_mapping, truth)``; the truth is at the reference time (first reading).
    """
    rng = np.random.default_rng(seed)
    truth = truth or Truth()
    n_pos = len(scheme_positions(scheme, truth.I, np.random.default_rng(0))) * repeat
    t_read = start + interval * np.arange(n_pos)
    # field model: true vector at reference plus smooth variation (nT), NED components
    D0, I0 = np.radians(truth.D), np.radians(truth.I)
    H0 = truth.F * np.cos(I0)
    B0 = np.array([H0 * np.cos(D0), H0 * np.sin(D0), truth.F * np.sin(I0)])
    t_var = np.arange(start - 120.0, t_read[-1] + 121.0, 1.0)
    ph = rng.uniform(0, 2 * np.pi, 3)
    per = rng.uniform(900, 3600, 3)

    field_at = _FieldModel(B0, variation, start, ph, per).at

    Dr, Ir, Fr, _ = field_at(t_read)
    r = simulate_readings(
        truth, scheme, rng, noise, setting, dD=Dr - D0, dI=Ir - I0, F=Fr, repeat=repeat, scale=scale
    )
    az_mark_off = mark_left - mark_azimuth
    hz = np.where(r["meridian"], r["phi"], (r["phi"] + az_mark_off) % 360.0)
    readings = _reading_rows(t_read, hz, r)
    sess: dict = {
        "format": FORMAT,
        "station": station,
        "angle_unit": "deg",
        "sensor_sign": truth.sensor_sign,
        "expected_field": {"D": round(truth.D, 1), "I": round(truth.I, 1)},
        "mark": {
            "azimuth": mark_azimuth,
            "readings": [{"hz": mark_left, "v": 90}, {"hz": (mark_left + 180) % 360, "v": 270}],
        },
        "readings": readings,
        "reference_time": format_iso(t_read[0]),
    }
    if with_variometer:
        sess["variometer"] = _variometer_block(truth, field_at(t_var), t_var, t_read[0], B0, orientation)
    if scalar:
        ts = t_read[::2]
        _, _, Fs, _ = field_at(ts)
        sess["scalar"] = {
            "samples": [{"time": format_iso(a), "f": round(float(b), 2)} for a, b in zip(ts, Fs, strict=True)]
        }
    else:
        sess["field"] = {"f": round(truth.F, 2)}
    truth.variation = {"amplitude_nT": variation}
    return sess, truth
