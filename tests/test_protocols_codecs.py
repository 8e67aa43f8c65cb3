"""Byte-level tests of the pure protocol codecs, with hypothesis round trips and fuzzing."""

from __future__ import annotations

import math
import struct
from datetime import UTC, datetime, timedelta

import pytest
from diflux.drivers.protocols import (
    LINE_FORMATS,
    VARIO_FRAME_LEN,
    ProtocolError,
    RegisterField,
    RegisterMap,
    crc16_ccitt,
    day_time_near,
    decode_gsm90,
    decode_line,
    decode_registers,
    decode_vario_frame,
    encode_gsm90,
    encode_line,
    encode_registers,
    encode_vario_frame,
)
from hypothesis import given, settings
from hypothesis import strategies as st

FAST = settings(max_examples=200, deadline=None)


def test_crc16_ccitt_check_value():
    # the standard check value of CRC-16/CCITT-FALSE for "123456789"
    assert crc16_ccitt(b"123456789") == 0x29B1


def test_plain_line_documented_bytes():
    fmt = LINE_FORMATS["plain"]
    assert encode_line(fmt, {"s": 123.456}) == b"+00123.46\r\n"
    assert encode_line(fmt, {"s": -17958.5}) == b"-17958.50\r\n"
    assert decode_line(fmt, b"+00123.46\r\n") == ({"s": 123.46}, "ok")
    assert decode_line(fmt, b"  -5.1") == ({"s": -5.1}, "ok")


def test_labelled_line_status_and_pT_scale():
    lab = LINE_FORMATS["labelled"]
    assert encode_line(lab, {"s": -2.25}, "OVL") == b"S=-000002.2 nT OVL\r\n"
    assert decode_line(lab, b"S=-000002.2 nT OVL\r\n") == ({"s": -2.2}, "ovl")
    assert decode_line(lab, b"S=+000012.5 nT OK\r\n") == ({"s": 12.5}, "ok")
    pt = LINE_FORMATS["pT"]
    assert encode_line(pt, {"s": -1.2346}) == b"-00000001235\r\n"
    values, _ = decode_line(pt, b"-00000001235\r\n")
    assert values["s"] == pytest.approx(-1.235)


@pytest.mark.parametrize(
    "line", [b"", b"abc\r\n", b"+1.2.3\r\n", b"\xff\xfe\r\n", b"1" * 200 + b"\r\n", b"nan\r\n"]
)
def test_plain_line_rejects_garbage(line):
    with pytest.raises(ProtocolError):
        decode_line(LINE_FORMATS["plain"], line)


@FAST
@given(st.floats(-99999.0, 99999.0, allow_nan=False), st.sampled_from(["plain", "labelled", "pT"]))
def test_line_round_trip(s, name):
    fmt = LINE_FORMATS[name]
    values, status = decode_line(fmt, encode_line(fmt, {"s": s}))
    step = {"plain": 0.005, "labelled": 0.05, "pT": 0.0005}[name]
    assert abs(values["s"] - s) <= step + 1e-9
    assert status == "ok"


@FAST
@given(st.binary(max_size=120), st.sampled_from(list(LINE_FORMATS)))
def test_line_decoder_fuzz(data, name):
    try:
        values, status = decode_line(LINE_FORMATS[name], data)
    except ProtocolError:
        return
    assert all(math.isfinite(v) for v in values.values())
    assert isinstance(status, str)


def _frame_fixture():
    t = datetime(2026, 3, 1, 12, 0, 5, 100000, tzinfo=UTC)
    rows = [(10.0 + k, -2.5, 100.001) for k in range(10)]
    return t, rows, encode_vario_frame(t, rows, tag=7, interval=0.1, temperature=21.5)


def test_vario_frame_documented_layout():
    t, rows, frame = _frame_fixture()
    assert len(frame) == VARIO_FRAME_LEN == 141
    assert frame[:2] == b"\xa5\x5a"
    assert frame[2] == 7 and frame[3] == 1  # tag, GPS locked
    assert struct.unpack_from("<H", frame, 4)[0] == 2026
    assert tuple(frame[6:11]) == (3, 1, 12, 0, 5)
    assert struct.unpack_from("<I", frame, 11)[0] == 100000
    assert struct.unpack_from("<H", frame, 15)[0] == 100  # ms
    assert struct.unpack_from("<h", frame, 17)[0] == 2150
    assert struct.unpack_from("<3i", frame, 19) == (10000, -2500, 100001)  # pT
    assert struct.unpack_from("<H", frame, 139)[0] == crc16_ccitt(frame[2:139])
    fr = decode_vario_frame(frame)
    assert fr.tag == 7 and fr.gps_locked and fr.time == t and fr.temperature == 21.5
    assert fr.samples[3] == pytest.approx((13.0, -2.5, 100.001))
    assert fr.sample_time(9) == t + timedelta(seconds=0.9)


def test_vario_frame_rejects_bad_checksum_and_length():
    _, _, frame = _frame_fixture()
    bad = bytearray(frame)
    bad[50] ^= 0x01
    with pytest.raises(ProtocolError, match="checksum"):
        decode_vario_frame(bytes(bad))
    with pytest.raises(ProtocolError, match="length"):
        decode_vario_frame(frame[:-1])
    with pytest.raises(ProtocolError, match="sync"):
        decode_vario_frame(b"\x00\x00" + frame[2:])


_component = st.floats(-2_000_000.0, 2_000_000.0, allow_nan=False)


@FAST
@given(
    st.datetimes(datetime(2000, 1, 1), datetime(2099, 12, 31), timezones=st.just(UTC)),
    st.lists(st.tuples(_component, _component, _component), min_size=10, max_size=10),
    st.booleans(),
)
def test_vario_frame_round_trip(t, rows, locked):
    fr = decode_vario_frame(encode_vario_frame(t, rows, gps_locked=locked))
    assert fr.time == t and fr.gps_locked == locked
    for got, want in zip(fr.samples, rows, strict=True):
        assert got == pytest.approx(want, abs=0.0006)


@FAST
@given(st.binary(min_size=VARIO_FRAME_LEN, max_size=VARIO_FRAME_LEN))
def test_vario_decoder_fuzz(data):
    data = b"\xa5\x5a" + data[2:]
    try:
        fr = decode_vario_frame(data)
    except ProtocolError:
        return
    assert len(fr.samples) == 10


@FAST
@given(st.binary(min_size=VARIO_FRAME_LEN - 2, max_size=VARIO_FRAME_LEN - 2))
def test_vario_decoder_fuzz_with_valid_crc(payload):
    """Random payloads with a correct CRC: either a frame or a clear ProtocolError (bad date)."""
    frame = b"\xa5\x5a" + payload[:-2] + struct.pack("<H", crc16_ccitt(payload[:-2]))
    frame = frame[:VARIO_FRAME_LEN]
    try:
        decode_vario_frame(frame)
    except ProtocolError as err:
        assert str(err)


def test_gsm90_documented_line():
    t = datetime(2026, 5, 4, 23, 59, 58, 730000, tzinfo=UTC)
    line = encode_gsm90(t, 48123.456, 0)
    assert line == b"235958.7 48123.46 00\r\n"
    sod, f, err = decode_gsm90(line)
    assert sod == pytest.approx(86398.7) and f == 48123.46 and err == 0
    assert decode_gsm90(b"000001.0 35000.00 07\r\n")[2] == 7


@pytest.mark.parametrize(
    "line",
    [b"246000.0 48000.00 00", b"126100.0 48000.00 00", b"120000.0 1234.00 00", b"hello", b""],
)
def test_gsm90_rejects(line):
    with pytest.raises(ProtocolError):
        decode_gsm90(line)


@FAST
@given(
    st.datetimes(datetime(2000, 1, 1), datetime(2099, 1, 1), timezones=st.just(UTC)),
    st.floats(15000.0, 99999.0),
    st.integers(0, 99),
)
def test_gsm90_round_trip(t, f, err):
    sod, f2, err2 = decode_gsm90(encode_gsm90(t, f, err))
    assert abs(f2 - f) <= 0.005 + 1e-9 and err2 == err
    want = t.hour * 3600 + t.minute * 60 + t.second + int(t.microsecond / 100000) / 10
    assert sod == pytest.approx(want)


@FAST
@given(st.binary(max_size=60))
def test_gsm90_decoder_fuzz(data):
    try:
        sod, f, err = decode_gsm90(data)
    except ProtocolError:
        return
    assert 0 <= sod < 86400 and 15000 <= f <= 120000 and err >= 0


def test_day_time_near_midnight():
    near = datetime(2026, 1, 2, 0, 0, 0, 500000, tzinfo=UTC)
    assert day_time_near(86399.9, near) == datetime(2026, 1, 1, 23, 59, 59, 900000, tzinfo=UTC)
    assert day_time_near(0.2, near) == datetime(2026, 1, 2, 0, 0, 0, 200000, tzinfo=UTC)


def _map(word="big", byte="big"):
    return RegisterMap(
        "test",
        (
            RegisterField("x", 10, "float32"),
            RegisterField("t", 12, "int16", scale=0.01, unit="degC"),
            RegisterField("n", 13, "uint32"),
            RegisterField("z", 15, "int32", scale=0.001),
        ),
        word_order=word,
        byte_order=byte,
    )


def test_registers_documented_words():
    m = _map()
    regs = encode_registers(m, {"x": 1.0, "t": -1.5, "n": 0x12345678, "z": 2.5})
    assert regs[:2] == [0x3F80, 0x0000]  # 1.0f big-endian
    assert regs[2] == (-150) & 0xFFFF
    assert regs[3:5] == [0x1234, 0x5678]
    assert regs[5:7] == [0, 2500]
    lw = encode_registers(_map("little"), {"x": 1.0})
    assert lw[:2] == [0x0000, 0x3F80]
    bs = encode_registers(_map("big", "little"), {"x": 1.0})
    assert bs[:2] == [0x803F, 0x0000]
    assert decode_registers(m, regs, 10) == pytest.approx({"x": 1.0, "t": -1.5, "n": 0x12345678,
                                                           "z": 2.5})  # fmt: skip


def test_registers_reject_short_read_and_overflow():
    m = _map()
    with pytest.raises(ProtocolError, match="not in the"):
        decode_registers(m, [0] * 4, 10)
    with pytest.raises(ValueError, match="does not fit"):
        encode_registers(m, {"t": 400.0})
    with pytest.raises(ProtocolError):
        decode_registers(m, [0x7FC0, 0] + [0] * 5, 10)  # NaN float


@FAST
@given(
    st.floats(-1e6, 1e6, allow_nan=False),
    st.integers(-32768, 32767),
    st.integers(0, 2**32 - 1),
    st.sampled_from(["big", "little"]),
    st.sampled_from(["big", "little"]),
)
def test_registers_round_trip(x, t_raw, n, word, byte):
    m = _map(word, byte)
    vals = {"x": x, "t": t_raw * 0.01, "n": float(n), "z": 1.234}
    got = decode_registers(m, encode_registers(m, vals), 10)
    assert got["x"] == pytest.approx(x, rel=1e-6, abs=1e-6)
    assert got["t"] == pytest.approx(t_raw * 0.01)
    assert got["n"] == n and got["z"] == pytest.approx(1.234)


@FAST
@given(st.lists(st.integers(0, 0xFFFF), min_size=0, max_size=10))
def test_registers_decoder_fuzz(regs):
    try:
        out = decode_registers(_map(), regs, 10)
    except ProtocolError:
        return
    assert all(math.isfinite(v) for v in out.values())
