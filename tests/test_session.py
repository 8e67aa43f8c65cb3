"""Session parsing: the contract's structure, units, and clear messages for bad input."""

import copy
import json

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from diflux.errors import InputError
from diflux.evaluation.synth import simulate_session
from diflux.io.session import load_session

BASE, _ = simulate_session(seed=5, with_variometer=False, scalar=False)


def _with(**changes):
    d = copy.deepcopy(BASE)
    d.update(changes)
    return d


def _err(mapping) -> str:
    with pytest.raises(InputError) as e:
        load_session(mapping, name="set.yaml")
    return str(e.value)


def test_contract_example_parses_in_json_and_yaml(tmp_path):
    for suffix, dump in ((".json", json.dumps), (".yaml", yaml.safe_dump)):
        p = tmp_path / f"s{suffix}"
        p.write_text(dump(BASE))
        s = load_session(p)
        assert s.n == len(BASE["readings"])
        assert s.mark_azimuth == pytest.approx(180.1372)
        assert s.field_f == pytest.approx(BASE["field"]["f"])


def test_gon_and_dms_units():
    g = _with(angle_unit="gon", mark={"azimuth": 200.0, "readings": [{"hz": 100.0, "v": 100.0}]})
    for r in g["readings"]:
        r["hz"] = r["hz"] / 0.9
        r["v"] = r["v"] / 0.9
    s = load_session(g)
    assert s.mark_azimuth == pytest.approx(180.0)
    assert s.v[0] == pytest.approx(BASE["readings"][0]["v"])
    d = _with(angle_unit="dms")
    d["readings"][0]["hz"] = "250°11'16\""
    assert load_session(d).hz[0] == pytest.approx(250 + 11 / 60 + 16 / 3600)


def test_mark_face_left_equivalent():
    s = load_session(
        _with(mark={"azimuth": 10.0, "readings": [{"hz": 20.0, "v": 90}, {"hz": 200.002, "v": 270}]})
    )
    assert s.mark_left == pytest.approx(20.001)


@pytest.mark.parametrize(
    "change, words",
    [
        ({"format": "magpy"}, ["format", "not supported"]),
        ({"angle_unit": "rad"}, ["angle_unit", "'rad'"]),
        ({"sensor_sign": 2}, ["sensor_sign", "+1 or -1"]),
        ({"readingz": []}, ["unknown key 'readingz'", "did you mean 'readings'"]),
        ({"mark": {"azimuth": 10, "readings": [{"hz": 20}]}}, ["mark reading 0", "face is missing"]),
        ({"field": None}, ["no total field"]),
    ],
)
def test_bad_top_level_input_is_named(change, words):
    msg = _err(_with(**change))
    assert msg.startswith("set.yaml")
    for w in words:
        assert w in msg


@pytest.mark.parametrize(
    "key, value, words",
    [
        ("v", 400.0, ["reading 2", "v = 400.0 is out of range 0 .. 360 deg"]),
        ("hz", "abc", ["reading 2", "hz"]),
        ("s", "nan", ["reading 2", "s must be a finite number (nT)"]),
        ("time", "yesterday", ["reading 2", "not ISO 8601"]),
        ("time", "2018-08-29T07:00:00Z", ["reading 2", "times out of order"]),
        ("face", "up", ["reading 2", "'left' or 'right'"]),
        ("colour", 1, ["reading 2", "unknown key 'colour'"]),
    ],
)
def test_bad_reading_is_named(key, value, words):
    d = copy.deepcopy(BASE)
    d["readings"][2][key] = value
    msg = _err(d)
    for w in words:
        assert w in msg, msg


def test_gon_range_checked():
    d = _with(angle_unit="gon")
    d["readings"][0]["v"] = 399.0
    d["readings"][1]["v"] = 401.0
    assert "reading 1" in _err(d) and "0 .. 400 gon" in _err(d)


def test_malformed_files_name_file_and_line(tmp_path):
    p = tmp_path / "broken.json"
    p.write_text('{"format": "diflux-session/1",\n "readings": [\n}')
    msg = _err(p)
    assert "broken.json" in msg and "line 3" in msg
    p = tmp_path / "broken.yaml"
    p.write_text("format: diflux-session/1\nreadings:\n  - {time: 2018-08-29T07:42:00Z, hz: [1,\n")
    assert "broken.yaml" in _err(p) and "invalid YAML" in _err(p)
    assert "no such file" in _err(tmp_path / "missing.yaml")


json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner, max_size=4),
    max_leaves=20,
)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.dictionaries(st.sampled_from(sorted(BASE) + ["junk"]), json_values, max_size=8))
def test_garbage_sessions_give_input_error_only(garbage):
    d = copy.deepcopy(BASE)
    d.update(garbage)
    try:
        load_session(d)
    except InputError as e:
        assert str(e)


@settings(max_examples=300, deadline=None)
@given(st.integers(0, 5), st.sampled_from(["time", "hz", "v", "s", "meridian", "label"]), json_values)
def test_garbage_readings_give_input_error_only(i, key, value):
    d = copy.deepcopy(BASE)
    d["readings"][i][key] = value
    try:
        s = load_session(d)
        assert np.all(np.isfinite(s.hz)) and np.all((s.v >= 0) & (s.v <= 360))
    except InputError as e:
        assert "reading" in str(e)


@settings(max_examples=200, deadline=None)
@given(st.text(max_size=200))
def test_garbage_text_files(tmp_path_factory, text):
    p = tmp_path_factory.mktemp("g") / "g.yaml"
    p.write_text(text)
    try:
        load_session(p)
    except InputError as e:
        assert "g.yaml" in str(e)
