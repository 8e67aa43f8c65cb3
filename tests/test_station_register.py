"""The station register: epochs of pillars, marks and instruments, events, validation, reduction."""

from __future__ import annotations

import math

import numpy as np
import pytest

from diflux.errors import InputError
from diflux.io.station import entries_at, load_station, reduce_to_reference

REGISTER = """\
code: DFX
latitude: 52.07
longitude: 12.68
reference_pillar: A
pillars:
  A: {f_difference: 0.0}
  B:
    f_difference: -1.6
    dD: 0.12
    dI: -0.05
    dF: 0.8
    epochs:
      - {end: 2026-06-01}
      - {begin: 2026-06-01, dD: 0.15}
marks:
  M1: {pillar: A, azimuth: 178.3455}
  M2:
    pillar: B
    azimuth: 92.1170
    epochs:
      - {end: 2026-09-01}
      - {begin: 2026-09-01, azimuth: 92.1182}
instruments:
  theodolite: [{name: Zeiss 010B, serial: "160123", begin: 2020-01-01}]
  variometer:
    - {name: LEMI-025, serial: "1101", end: 2026-07-14T10:00:00Z}
    - {name: LEMI-025, serial: "1180", begin: 2026-07-14T10:00:00Z}
events:
  - {time: 2026-07-14T10:00:00Z, what: variometer electronics swapped, breaks: [H, D, Z]}
  - {time: 2026-03-02T08:00:00Z, what: hut painted}
baseline: adopted.json
"""


def _write(tmp_path, text, name="station.yaml"):
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def test_epochs_select_the_entries_valid_at_a_time(tmp_path):
    reg = load_station(_write(tmp_path, REGISTER))
    before = entries_at(reg, "2026-05-31T23:59:59Z", "B", "M2")
    after = entries_at(reg, "2026-06-01T00:00:00Z", "B", "M2")  # begin is included
    assert before.pillar.dD == 0.12 and after.pillar.dD == 0.15
    assert after.pillar.dI == -0.05 and after.pillar.f_difference == -1.6  # inherited
    assert before.mark.azimuth == 92.1170
    assert entries_at(reg, "2026-09-01", "B", "M2").mark.azimuth == 92.1182
    serials = [i.serial for i in entries_at(reg, "2026-07-14T09:59:59Z").instruments]
    assert serials == ["160123", "1101"]
    serials = [i.serial for i in entries_at(reg, "2026-07-14T10:00:00Z").instruments]
    assert serials == ["160123", "1180"]
    d = after.as_dict()
    assert d["pillar"] == "B" and d["pillar_epoch"] == "[2026-06-01T00:00:00, ...)"
    assert d["reference_pillar"] == "A" and d["mark"] == "M2"


def test_events_breaks_and_baseline_path(tmp_path):
    reg = load_station(_write(tmp_path, REGISTER))
    assert [e.what for e in reg.events] == ["hut painted", "variometer electronics swapped"]
    assert [e.breaks for e in reg.breaks()] == [("H", "D", "Z")]
    assert reg.baseline == str(tmp_path / "adopted.json")


def test_profile_at_a_time_gives_the_valid_values(tmp_path):
    reg = load_station(_write(tmp_path, REGISTER)).at("2026-10-01")
    assert reg.marks["M2"].azimuth == 92.1182 and reg.pillars["B"].dD == 0.15


def test_todays_station_file_stays_valid():
    st = load_station()
    assert st.pillars["B"].f_difference == -1.6 and st.reference_pillar == "A"
    e = entries_at(st, "2026-01-01", "B", "M2")
    assert (e.pillar.dD, e.pillar.dI, e.pillar.dF) == (0.0, 0.0, 0.0)
    assert e.mark.azimuth == 92.1170


EVENT = "  - {time: 2026-03-02T08:00:00Z, what: hut painted}\n"


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ("- {end: 2026-06-01}", "- {end: 2026-07-01}", "station.pillars.B.epochs[1]: epoch"),
        ("dF: 0.8", "dF: soon", "station.pillars.B.dF: must be a number"),
        (EVENT, EVENT + "  - {time: yesterday, what: x}\n", "station.events[2].time: must be a date"),
        (EVENT, EVENT + "  - {time: now, what: x}\n", "station.events[2].time: must be a date"),
        (EVENT, EVENT + "  - {time: '', what: x}\n", "station.events[2].time: must be a date"),
        (
            EVENT,
            EVENT + "  - {time: '2026-03-02T10:00:00+02:00', what: x}\n",
            "station.events[2].time: must be a date or UTC time like 2026-07-14T10:00:00Z",
        ),
        (
            EVENT,
            EVENT + "  - {time: 2026-01-01, what: x, breaks: [Q]}\n",
            "station.events[2].breaks: must be",
        ),
        (
            "instruments:\n",
            "instruments:\n  fluxgate: [{serial: 1}]\n",
            "station.instruments.fluxgate[0].name: missing",
        ),
        (
            "reference_pillar: A",
            "reference_pillar: Q",
            "station.reference_pillar: 'Q' is not one of the pillars",
        ),
        ("baseline:", "colour: red\nbaseline:", "station.colour: unknown key"),
    ],
)
def test_errors_name_file_and_key(tmp_path, old, new, message):
    assert old in REGISTER
    p = _write(tmp_path, REGISTER.replace(old, new, 1))
    with pytest.raises(InputError) as err:
        load_station(p)
    assert str(err.value).startswith(f"{p}: {message}")


def test_reference_pillar_must_have_no_difference(tmp_path):
    p = _write(tmp_path, "code: ABC\nlatitude: 1\nlongitude: 2\npillars: {A: {dF: 1.0}, B: {}}\n")
    with pytest.raises(InputError, match="reference pillar's dD, dI, dF must be 0"):
        load_station(p)


def test_pillar_without_an_epoch_at_the_time(tmp_path):
    text = REGISTER.replace("      - {end: 2026-06-01}\n", "")
    reg = load_station(_write(tmp_path, text))
    with pytest.raises(InputError, match=r"station.pillars.B: no epoch valid at 2026-01-01"):
        entries_at(reg, "2026-01-01", "B")


def test_reduction_to_the_reference_pillar_matches_the_field_there():
    """Base values reduced with dD, dI, dF equal those computed from the field on the
    reference pillar (absolute there minus the same variometer reading)."""
    from diflux.io.station import PillarEpoch

    D, I, F = 4.3, 64.4, 48620.0
    diff = PillarEpoch("B", dD=0.3, dI=-0.2, dF=1.5)
    var_h, var_d, var_z = 20900.0, 0.08, 43800.0  # variometer reading (nT, deg, nT)
    H, Z = F * math.cos(math.radians(I)), F * math.sin(math.radians(I))
    base = (H - var_h, D - var_d, Z - var_z)
    got = reduce_to_reference("HEZ", base, (D, I, F), diff)
    I2, F2 = I - 0.2 / 60, F + 1.5
    want = (
        F2 * math.cos(math.radians(I2)) - var_h,
        D + 0.3 / 60 - var_d,
        F2 * math.sin(math.radians(I2)) - var_z,
    )
    assert np.allclose(got, want, atol=1e-9)
    assert np.allclose(reduce_to_reference("HEZ", base, (D, I, F), PillarEpoch("A")), base)
    # XYZ: the reduced base values are the field difference in X, Y, Z
    x = reduce_to_reference("XYZ", (0.0, 0.0, 0.0), (D, I, F), diff)
    assert math.isclose(
        math.hypot(
            math.hypot(
                x[0] + F * math.cos(math.radians(I)) * math.cos(math.radians(D)),
                x[1] + F * math.cos(math.radians(I)) * math.sin(math.radians(D)),
            ),
            x[2] + Z,
        ),
        F2,
        abs_tol=1e-6,
    )
