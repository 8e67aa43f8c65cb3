"""Schemes and predicted zero positions, checked against the instrument model."""

from __future__ import annotations

import math

import numpy as np
import pytest
from vector_model import fluxgate_reading_vector

from diflux.core.geometry import hz_from_phi, phi_from_hz
from diflux.core.model import fluxgate_reading, pointing_vector
from diflux.errors import InputError
from diflux.guidance.scheme import (
    DIRECTIONS,
    FieldGuess,
    Scheme,
    adjust_s_scheme,
    conventional_scheme,
    default_scheme,
    offers_equatorial,
    predict,
    predict_all,
    scheme_by_name,
    scheme_from_mapping,
    scheme_from_yaml,
    suggest_alpha,
)

R = math.radians


def s_at(g: FieldGuess, phi: float, xi: float) -> float:
    return float(
        fluxgate_reading_vector(
            R(g.D),
            R(g.I),
            g.F,
            R(phi),
            R(xi),
            R(g.delta),
            R(g.epsilon),
            g.s_offset,
            g.sensor_sign,
        )
    )


def test_alpha_niemegk_and_bounds():
    assert suggest_alpha(67.5) == 20.0  # seed 4.2: Niemegk
    for inc in np.linspace(-88, 88, 81):
        a = suggest_alpha(inc)
        assert 0 < a < 90 - abs(inc)
        assert a <= 30.0


@pytest.mark.parametrize("inc", [-75.0, -40.0, -8.0, 0.0, 3.0, 25.0, 67.5, 81.0, 86.0])
@pytest.mark.parametrize("make", ["adjust-s", "adjust-s-ab", "conventional", "equatorial"])
def test_predicted_zero_nulls_the_model(inc, make):
    g = FieldGuess(D=-7.3, I=inc, delta=0.02, epsilon=-0.07, s_offset=15.0, F=47000.0)
    scheme = scheme_by_name(make, inc)
    preds = predict_all(scheme, g)
    for p, pred in zip(scheme.positions, preds, strict=True):
        assert pred is not None, p.label
        assert abs(s_at(g, pred.phi, pred.xi)) < 1e-6, p.label
        # the face is respected
        assert (180 < pred.xi < 360) == (p.face == "R"), p.label
        if p.adjust == "hz":
            assert pred.xi == p.xi
    # positions are distinct telescope orientations (no two predicted poses equal)
    poses = {(round(pr.phi, 3), round(pr.xi, 3)) for pr in preds}
    assert len(poses) == len(preds)


def test_adjust_s_directions_at_niemegk():
    g = FieldGuess(D=4.0, I=67.5)
    s = adjust_s_scheme(67.5, ab=True)
    assert [p.label for p in s.positions] == [
        "1 E up",
        "2 W down",
        "3 E down",
        "4 W up",
        "5",
        "6",
        "6a",
        "6b",
        "7",
        "8",
        "8a",
        "8b",
    ]
    for p in s.positions:
        pred = predict(p, g)
        pointing = pred.phi + (180 if p.face == "R" else 0)
        rel = (pointing - g.D) % 360
        # the predicted telescope direction is within 40 deg of the seed's compass direction
        assert abs((rel - p.toward + 180) % 360 - 180) < 40, (p.label, rel)
        # the pointing vector really is perpendicular to the field
        b = np.array(
            [
                math.cos(R(67.5)) * math.cos(R(4)),
                math.cos(R(67.5)) * math.sin(R(4)),
                math.sin(R(67.5)),
            ]
        )
        assert abs(pointing_vector(R(pred.phi), R(pred.xi)) @ b) < 1e-9


def test_tilted_zeros_from_closed_form():
    # cos(x) = tan(alpha) tan(I) for the upward tilted face-left position (no misalignment)
    inc, a = 60.0, suggest_alpha(60.0)
    s = adjust_s_scheme(inc, a)
    pred = predict(s.positions[4], FieldGuess(D=0.0, I=inc))
    x = math.degrees(math.acos(math.tan(R(a)) * math.tan(R(inc))))
    assert pred.phi == pytest.approx(x, abs=1e-9)


def test_too_steep_tilt_is_refused_and_has_no_zero():
    with pytest.raises(InputError, match="below 90 - |I|"):
        adjust_s_scheme(67.5, alpha=25.0)
    custom = scheme_from_mapping({"positions": [{"label": "X", "v": 60, "toward": "N"}]})
    assert predict(custom.positions[0], FieldGuess(D=0, I=67.5)) is None


def test_equatorial_offer_and_no_steep_telescope():
    assert offers_equatorial(10) and not offers_equatorial(-45)
    s = default_scheme(-5.0)
    assert s.name == "equatorial"
    g = FieldGuess(D=-20, I=-5.0)
    for p in s.positions:
        pred = predict(p, g)
        elevation = abs(90 - pred.xi % 180)
        assert elevation <= 30.0 + 1e-9
    # the conventional scheme needs a nearly vertical telescope there
    conv = [predict(p, g) for p in conventional_scheme().positions[4:]]
    assert all(abs(90 - pr.xi % 180) > 80 for pr in conv)
    assert default_scheme(67.5).name == "adjust-s"


def test_hz_phi_roundtrip_and_mark():
    assert hz_from_phi(10.0, 180.0, 335.0) == pytest.approx(165.0)
    for phi in np.linspace(0, 359, 17):
        assert phi_from_hz(hz_from_phi(phi, 123.4, 10.0), 123.4, 10.0) == pytest.approx(phi)
    g = FieldGuess(D=3, I=65)
    p = adjust_s_scheme(65).positions[0]
    pr = predict(p, g, mark_azimuth=180.0, hz_mark_left=20.0)
    assert pr.hz == pytest.approx((pr.phi - 180 + 20) % 360)


def test_scheme_dict_roundtrip():
    s = adjust_s_scheme(50, ab=True)
    assert Scheme.from_dict(s.as_dict()) == s


def test_custom_yaml(tmp_path):
    f = tmp_path / "s.yaml"
    f.write_text(
        "name: mine\nalpha: 15\npositions:\n"
        "  - {label: E1, v: 90, toward: E}\n"
        "  - {label: T1, v: 90 - alpha, toward: NNE}\n"
        "  - {label: T2, v: 270 + alpha, toward: 300}\n"
        "  - {label: NU, adjust: v, toward: N, face: L}\n"
    )
    s = scheme_from_yaml(f, 60)
    assert s.name == "mine" and s.alpha == 15
    assert [p.xi for p in s.positions] == [90, 75, 285, None]
    assert [p.face for p in s.positions] == ["L", "L", "R", "L"]
    assert s.positions[1].toward == DIRECTIONS["NNE"]
    assert scheme_by_name(str(f), 60).name == "mine"
    g = FieldGuess(D=1, I=60)
    for p in s.positions:
        pr = predict(p, g)
        assert abs(s_at(g, pr.phi, pr.xi)) < 1e-6


@pytest.mark.parametrize(
    "text,match",
    [
        ("positions: 3\n", "non-empty list"),
        ("positions:\n  - {label: A, v: 90, toward: UP}\n", "position 1: toward"),
        ("positions:\n  - {label: A, v: 400, toward: E}\n", "position 1: v = 400"),
        ("positions:\n  - {label: A, v: 90 - alpha, toward: E}\n", "no alpha"),
        ("positions:\n  - {label: A, v: 90, toward: E, colour: red}\n", "unknown key .colour."),
        ("positions:\n  - {label: A, v: 90, toward: E, face: R}\n", "does not match"),
        ("foo: [\n", "line"),
    ],
)
def test_custom_yaml_errors_name_file_and_position(tmp_path, text, match):
    f = tmp_path / "bad.yaml"
    f.write_text(text)
    with pytest.raises(InputError, match=match) as info:
        scheme_from_yaml(f)
    assert str(f) in str(info.value)


def test_unknown_scheme_name():
    with pytest.raises(InputError, match="unknown scheme"):
        scheme_by_name("zigzag", 60)


def test_scalar_form_agrees():
    g = FieldGuess(D=2, I=70, delta=0.1, epsilon=0.2, s_offset=-5, F=49000, sensor_sign=-1)
    for p in adjust_s_scheme(70).positions:
        pr = predict(p, g)
        a = fluxgate_reading(R(g.D), R(g.I), g.F, R(pr.phi), R(pr.xi), R(0.1), R(0.2), -5, -1)
        assert abs(float(a)) < 1e-6


@pytest.mark.parametrize(
    "text,match",
    [
        # these ended in a ValueError traceback before the declarative checks
        (
            "marks_before: two\npositions:\n  - {label: A, v: 90, toward: E}\n",
            "marks_before must be a whole number",
        ),
        ("alpha: steep\npositions:\n  - {label: A, v: 90, toward: E}\n", "alpha must be a number \\(deg\\)"),
        ("alpha: 120\npositions:\n  - {label: A, v: 90, toward: E}\n", "alpha = 120 deg is out of range"),
        (
            "positions:\n  - {label: A, v: 90, toward: E, optional: maybe}\n",
            "position 1: optional = .maybe. must be true or false",
        ),
        ("positions:\n  - {label: A, v: 90}\n", "position 1: toward .* is missing"),
        ("positions:\n  - {label: A, adjust: sideways, toward: E}\n", "adjust must be 'hz' or 'v'"),
        ("positions:\n  - [A, 90, E]\n", "position 1: must be a mapping like"),
    ],
)
def test_custom_yaml_bad_values_are_one_message(tmp_path, text, match):
    f = tmp_path / "bad.yaml"
    f.write_text(text)
    with pytest.raises(InputError, match=match) as info:
        scheme_from_yaml(f)
    assert str(f) in str(info.value) and "\n" not in str(info.value)
