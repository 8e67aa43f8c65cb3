"""Physics of the simulators against independent truth (vector model, base-value formulas)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from diflux.sim.field import FieldModel, igrf_main_field, main_field_from_dif
from diflux.sim.instruments import VariometerPhysics
from diflux.sim.theodolite import InstrumentErrors, SimulatedFluxgate, VirtualTheodolite
from vector_model import fluxgate_reading_vector

T0 = 1_790_000_000.0


def _field(**kw):
    return FieldModel(main_field_from_dif(4.0, 67.0, 49500.0), seed=5, **kw)


def test_field_is_seeded_and_continuous():
    a, b = _field(), _field()
    t = T0 + np.arange(0, 600, 0.1)
    assert np.array_equal(a.vector(t), b.vector(t))
    assert not np.array_equal(a.vector(t), FieldModel(a.main, seed=6).vector(t))
    step = np.abs(np.diff(a.vector(t), axis=1)).max()
    assert step < 0.05  # nT per 0.1 s when quiet


def test_daily_variation_and_disturbed_rates():
    q = _field(fluctuation=0.0)
    day = q.vector(T0 + np.arange(0, 86400, 600.0))
    span = day.max(axis=1) - day.min(axis=1)
    assert 10 < span.max() < 200  # tens of nT
    d = _field(disturbed=True, disturbance_amplitude=60.0)
    t = T0 + np.arange(0, 3600, 60.0)
    rate = np.abs(np.diff(d.vector(t), axis=1)).max()
    assert rate > 10  # tens of nT per minute


def test_igrf_field_is_plausible_for_niemegk():
    v = igrf_main_field(52.07, 12.68, 78.0, __import__("datetime").datetime(2026, 1, 1))
    F = float(np.linalg.norm(v))
    assert 49000 < F < 51000
    assert 65 < math.degrees(math.atan2(v[2], math.hypot(v[0], v[1]))) < 70


def test_mark_conversion():
    th = VirtualTheodolite(mark_azimuth=178.3455, hz_mark_left=12.3456)
    assert th.azimuth(12.3456) == pytest.approx(178.3455)
    hz = th.hz_for_azimuth(90.0)
    assert th.azimuth(hz) == pytest.approx(90.0)
    assert th.hz_for_azimuth(90.0, "right") == pytest.approx((hz + 180) % 360)


@pytest.mark.parametrize("hz, v", [(0, 90), (37.5, 270), (123.0, 60), (300.0, 250), (200, 110)])
def test_fluxgate_follows_the_vector_model(hz, v):
    field = _field()
    th = VirtualTheodolite(mark_azimuth=178.3455, hz_mark_left=12.3456, clock=lambda: T0)
    err = InstrumentErrors.from_arcmin(3.0, -4.0, 7.5, -1.0)
    fg = SimulatedFluxgate(field, th, err, tau=0.0, noise=0.0)
    th.set_pose(hz, v)
    t = T0 + 10
    st = field.at(t)
    phi = math.radians(hz - 12.3456 + 178.3455)
    want = fluxgate_reading_vector(
        st.D, st.I, st.F, phi, math.radians(v), err.delta, err.eps, err.s_off, err.c
    )
    assert fg.reading(t) == pytest.approx(float(want), abs=1e-6)


def test_fluxgate_settles_within_a_few_samples():
    field = _field()
    now = [T0]
    th = VirtualTheodolite(clock=lambda: now[0])
    fg = SimulatedFluxgate(field, th, InstrumentErrors(), tau=0.1, noise=0.0)
    th.set_pose(0, 90)
    now[0] = T0 + 10
    th.set_pose(90, 90)
    ts = now[0] + 0.1 * np.arange(25)
    err = np.array([fg.reading(t) - fg.true_reading(t) for t in ts])
    assert abs(err[0]) > 10000  # just after the turn: still the old reading (north vs east)
    assert abs(err[3]) < 0.06 * abs(err[0])  # a few samples later: mostly there
    assert abs(err[24]) < 0.01  # settled after 2.4 s
    assert fg.settled(ts[24]) and not fg.settled(ts[1])


@pytest.mark.parametrize("orientation", ["hez", "xyz"])
def test_variometer_base_values_reconstruct_the_field(orientation):
    """docs/physics.md ("Base values") formulas applied to the simulated readings give the field back."""
    field = _field()
    var = VariometerPhysics.for_field(field, orientation, T0, drift=3.0, noise=0.0)
    for t in (T0 + 100, T0 + 86400):
        r = var.true_readings(t)
        b = var.base_values(t)
        st = field.at(t)
        if orientation == "hez":
            h, e, z = r
            H = math.hypot(b["HB"] + h, e)
            D = math.radians(b["DB_deg"]) + math.atan2(e, b["HB"] + h)
            assert H == pytest.approx(st.H, abs=1e-6)
            assert D == pytest.approx(st.D, abs=1e-9)
            assert b["ZB"] + z == pytest.approx(st.z, abs=1e-6)
            assert abs(h) < 200 and abs(e) < 200
        else:
            assert np.allclose(np.array([b["XB"], b["YB"], b["ZB"]]) + r, [st.x, st.y, st.z])
    assert var.base_values(T0 + 86400)["ZB"] - var.base_values(T0)["ZB"] == pytest.approx(3.0)


def test_theodolite_readings_carry_the_configured_error_budget():
    """Circle readings = true pose + reading error (rms as configured), rounded to the
    resolution; mark sightings add the pointing error."""
    from diflux.sim.theodolite import VirtualTheodolite, parse_resolution

    assert parse_resolution("0.1'") == pytest.approx(1 / 600)
    assert parse_resolution('1"') == pytest.approx(1 / 3600)
    assert parse_resolution("0.1 mgon") == pytest.approx(0.00009)
    with pytest.raises(ValueError, match="resolution"):
        parse_resolution("2 arcsec")
    th = VirtualTheodolite(
        hz_mark_left=10.0, resolution=1 / 3600, circle_error=2.0, mark_pointing=3.0, seed=1
    )
    rng = np.random.default_rng(0)
    err_hz, err_v, err_mark = [], [], []
    for hz in rng.uniform(0, 360, 2000):
        r = th.set_pose(hz, 90.0)
        err_hz.append(((r.hz - hz + 180) % 360 - 180) * 3600)
        err_v.append((r.v - 90.0) * 3600)
        assert abs(r.hz * 3600 - round(r.hz * 3600)) < 1e-6  # whole arcseconds
        assert th.true_pose().hz == hz % 360
        m = th.set_pose(10.0, 90.0)
        err_mark.append(((m.hz - 10.0 + 180) % 360 - 180) * 3600)
    # rounding to 1" adds 1/sqrt(12) " rms
    assert np.std(err_hz) == pytest.approx(np.hypot(2.0, 0.29), rel=0.08)
    assert np.std(err_v) == pytest.approx(np.hypot(2.0, 0.29), rel=0.08)
    assert np.std(err_mark) == pytest.approx(np.sqrt(4 + 9 + 0.08), rel=0.08)
    assert abs(np.mean(err_hz)) < 0.2
