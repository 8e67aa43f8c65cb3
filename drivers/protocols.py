"""Pure encode/decode of the instrument protocols (bytes in, values out; no I/O, no clock).

Three serial protocols and one Modbus register map:

* **Fluxgate text lines** (:class:`LineFormat`): one reading per line, e.g. ``+00123.45\\r\\n``
  (nT) at 10 Hz.  The line format is a profile: a Python format ``template`` to encode and a
  regular expression ``pattern`` with named groups to decode, plus a scale to nT.
* **Framed binary variometer** (LEMI-025/036 style, :func:`encode_vario_frame`): a sync word,
  an instrument tag, GPS time of the first sample, a temperature, ten (c1, c2, c3) samples as
  signed 32-bit integers in pT and a CRC-16/CCITT over everything after the sync word.
  Layout (little-endian), 141 bytes in all::

      0  2  sync  A5 5A
      2  1  tag (instrument number)            3  1  flags (bit 0: GPS locked)
      4  2  year  6 1 month  7 1 day  8 1 hour  9 1 minute  10 1 second
      11 4  microseconds of the first sample  15 2  sample interval (ms)
      17 2  temperature (0.01 degC, signed)
      19 120  10 x 3 int32 samples (pT)
      139 2 CRC-16/CCITT-FALSE of bytes 2..138

* **GSM-90-style Overhauser lines** (:func:`encode_gsm90` / :func:`decode_gsm90`):
  ``hhmmss.s FFFFF.FF EE\\r\\n`` -- time of day (instrument clock, UTC), F in nT, error code
  (0 = good reading, anything else flags the sample).
* **Modbus register maps** (:class:`RegisterMap`): named values at register addresses, types
  int16/uint16/int32/uint32/float32, ``value = raw * scale + offset``, word order and byte order
  each big or little, in input or holding registers.

Every decoder raises :class:`ProtocolError` (a ``ValueError``) with a short reason on bad input;
it never returns garbage as a value.
"""

from __future__ import annotations

import math
import re
import struct
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime, timedelta


class ProtocolError(ValueError):
    """Bytes or registers that do not decode; ``str()`` says what is wrong."""


# --------------------------------------------------------------------------- fluxgate lines


@dataclass(frozen=True)
class LineFormat:
    """A text-line protocol: ``template`` encodes a values dict, ``pattern`` decodes a line.

    ``pattern`` is a regular expression (matched against the whole line without terminator)
    whose named groups are the value names; ``scale`` multiplies each decoded number to nT;
    ``status_group`` optionally names a group holding an instrument status word, where
    ``ok_status`` values mean a good reading.
    """

    name: str
    template: str
    pattern: str
    terminator: bytes = b"\r\n"
    scale: Mapping[str, float] = field(default_factory=dict)
    units: Mapping[str, str] = field(default_factory=lambda: {"s": "nT"})
    status_group: str | None = None
    ok_status: tuple[str, ...] = ("OK",)
    max_length: int = 80

    def regex(self) -> re.Pattern[str]:
        return _compile(self.pattern)

    def value_names(self) -> list[str]:
        return [n for n in self.regex().groupindex if n != self.status_group]


_REGEX_CACHE: dict[str, re.Pattern[str]] = {}


def _compile(pattern: str) -> re.Pattern[str]:
    rx = _REGEX_CACHE.get(pattern)
    if rx is None:
        rx = _REGEX_CACHE[pattern] = re.compile(pattern)
    return rx


#: Built-in fluxgate line profiles (select by name in the instruments configuration).
LINE_FORMATS: dict[str, LineFormat] = {
    "plain": LineFormat(
        name="plain",
        template="{s:+09.2f}",
        pattern=r"\s*(?P<s>[-+]?\d{1,6}\.\d{1,3})\s*",
    ),
    "labelled": LineFormat(
        name="labelled",
        template="S={s:+09.1f} nT {status}",
        pattern=r"S=\s*(?P<s>[-+]?\d{1,6}(?:\.\d{1,3})?) nT (?P<status>[A-Z]{2,4})",
        status_group="status",
        ok_status=("OK",),
    ),
    "pT": LineFormat(
        name="pT",
        template="{s_pT:+012d}",
        pattern=r"(?P<s>[-+]\d{6,11})",
        scale={"s": 0.001},
    ),
}


def encode_line(fmt: LineFormat, values: Mapping[str, float], status: str = "OK") -> bytes:
    """Encode one reading (values in nT) as a terminated ASCII line."""
    kw: dict[str, object] = {"status": status}
    for k, v in values.items():
        kw[k] = v
        kw[f"{k}_pT"] = int(round(v * 1000.0))
    return fmt.template.format(**kw).encode("ascii") + fmt.terminator


def decode_line(fmt: LineFormat, line: bytes) -> tuple[dict[str, float], str]:
    """Decode one line (with or without terminator) to (values in nT, status).

    Status is ``"ok"`` or the instrument's status word in lower case.
    """
    if len(line) > fmt.max_length + len(fmt.terminator):
        raise ProtocolError(f"line too long ({len(line)} bytes)")
    if line.endswith(fmt.terminator):
        line = line[: -len(fmt.terminator)]
    try:
        text = line.decode("ascii")
    except UnicodeDecodeError:
        raise ProtocolError(f"non-ASCII bytes in line {line[:40]!r}") from None
    m = fmt.regex().fullmatch(text)
    if m is None:
        raise ProtocolError(f"line does not match the {fmt.name!r} format: {text[:40]!r}")
    values: dict[str, float] = {}
    for name, raw in m.groupdict().items():
        if name == fmt.status_group:
            continue
        v = float(raw) * fmt.scale.get(name, 1.0)
        if not math.isfinite(v):
            raise ProtocolError(f"value {name}={raw!r} is not finite")
        values[name] = v
    status = "ok"
    if fmt.status_group:
        word = m.group(fmt.status_group)
        status = "ok" if word in fmt.ok_status else word.lower()
    return values, status


# --------------------------------------------------------------------------- binary variometer

VARIO_SYNC = b"\xa5\x5a"
VARIO_SAMPLES = 10
_VARIO_HEAD = struct.Struct("<BBHBBBBBIHh")  # tag flags year mon day h m s us interval temp
_VARIO_BODY = struct.Struct("<" + "i" * (3 * VARIO_SAMPLES))
VARIO_FRAME_LEN = len(VARIO_SYNC) + _VARIO_HEAD.size + _VARIO_BODY.size + 2
PT_PER_NT = 1000.0


def crc16_ccitt(data: bytes, crc: int = 0xFFFF) -> int:
    """CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF), as used by many instrument frames."""
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
    return crc


_CRC_TABLE = [crc16_ccitt(bytes([i]), 0) for i in range(256)]


def _crc(data: bytes) -> int:
    crc = 0xFFFF
    for byte in data:
        crc = ((crc << 8) & 0xFFFF) ^ _CRC_TABLE[((crc >> 8) ^ byte) & 0xFF]
    return crc


@dataclass(frozen=True)
class VarioFrame:
    """A decoded variometer frame: GPS time of sample 0, interval (s), samples (10, 3) in nT."""

    tag: int
    gps_locked: bool
    time: datetime
    interval: float
    temperature: float
    samples: tuple[tuple[float, float, float], ...]

    def sample_time(self, k: int) -> datetime:
        return self.time + timedelta(seconds=k * self.interval)


def encode_vario_frame(
    time: datetime,
    samples: Sequence[Sequence[float]],
    *,
    tag: int = 1,
    gps_locked: bool = True,
    interval: float = 0.1,
    temperature: float = 20.0,
) -> bytes:
    """Encode ten samples (nT, shape (10, 3)) whose first sample was taken at ``time`` (UTC)."""
    if len(samples) != VARIO_SAMPLES:
        raise ValueError(f"a frame holds {VARIO_SAMPLES} samples, got {len(samples)}")
    t = time.astimezone(UTC)
    head = _VARIO_HEAD.pack(
        tag & 0xFF,
        1 if gps_locked else 0,
        t.year,
        t.month,
        t.day,
        t.hour,
        t.minute,
        t.second,
        t.microsecond,
        int(round(interval * 1000)),
        int(round(temperature * 100)),
    )
    flat = [int(round(v * PT_PER_NT)) for row in samples for v in row]
    body = _VARIO_BODY.pack(*flat)
    payload = head + body
    return VARIO_SYNC + payload + struct.pack("<H", _crc(payload))


def decode_vario_frame(frame: bytes) -> VarioFrame:
    """Decode one complete frame (exactly :data:`VARIO_FRAME_LEN` bytes, starting with the sync)."""
    if len(frame) != VARIO_FRAME_LEN:
        raise ProtocolError(f"frame length {len(frame)} bytes, expected {VARIO_FRAME_LEN}")
    if frame[:2] != VARIO_SYNC:
        raise ProtocolError(f"frame does not start with sync A5 5A: {frame[:2].hex(' ')}")
    payload = frame[2:-2]
    (crc,) = struct.unpack("<H", frame[-2:])
    if _crc(payload) != crc:
        raise ProtocolError("checksum mismatch")
    tag, flags, year, mon, day, hh, mm, ss, us, interval_ms, temp = _VARIO_HEAD.unpack_from(payload)
    try:
        t = datetime(year, mon, day, hh, mm, ss, us, tzinfo=UTC)
    except (ValueError, OverflowError) as err:
        raise ProtocolError(f"invalid GPS time in frame: {err}") from None
    if interval_ms == 0:
        raise ProtocolError("sample interval 0 ms")
    flat = _VARIO_BODY.unpack_from(payload, _VARIO_HEAD.size)
    rows = tuple(tuple(flat[3 * k + j] / PT_PER_NT for j in range(3)) for k in range(VARIO_SAMPLES))
    return VarioFrame(tag, bool(flags & 1), t, interval_ms / 1000.0, temp / 100.0, rows)


def find_vario_frame(buf: bytes | bytearray) -> tuple[int, int]:
    """Where the next candidate frame starts: (index of the sync, bytes to discard before it).

    Returns ``(-1, n)`` when no sync is in the buffer (keep the last byte: it may be half a sync).
    """
    i = bytes(buf).find(VARIO_SYNC)
    if i < 0:
        keep = 1 if buf[-1:] == VARIO_SYNC[:1] else 0
        return -1, len(buf) - keep
    return i, i


# --------------------------------------------------------------------------- GSM-90 lines

_GSM90_RX = re.compile(r"(\d{2})(\d{2})(\d{2}(?:\.\d{1,3})?)\s+(\d{4,6}\.\d{1,3})\s+(\d{1,3})")
F_MIN, F_MAX = 15000.0, 120000.0


def encode_gsm90(t: datetime, f: float, err: int = 0) -> bytes:
    """Encode ``hhmmss.s FFFFF.FF EE\\r\\n`` for time ``t`` (UTC), F in nT and an error code."""
    t = t.astimezone(UTC)
    tenths = min(int(t.microsecond / 100000), 9)
    return f"{t:%H%M%S}.{tenths} {f:08.2f} {err:02d}\r\n".encode("ascii")


def decode_gsm90(line: bytes) -> tuple[float, float, int]:
    """Decode a GSM-90 line to (seconds of day, F in nT, error code)."""
    line = line.rstrip(b"\r\n")
    try:
        text = line.decode("ascii")
    except UnicodeDecodeError:
        raise ProtocolError(f"non-ASCII bytes in line {line[:40]!r}") from None
    m = _GSM90_RX.fullmatch(text.strip())
    if m is None:
        raise ProtocolError(f"not a 'hhmmss.s F err' line: {text[:40]!r}")
    hh, mm, ss = int(m.group(1)), int(m.group(2)), float(m.group(3))
    if hh > 23 or mm > 59 or ss >= 60.0:
        raise ProtocolError(f"invalid time of day {m.group(1)}:{m.group(2)}:{m.group(3)}")
    f = float(m.group(4))
    if not F_MIN <= f <= F_MAX:
        raise ProtocolError(f"F = {f} nT outside {F_MIN:.0f}..{F_MAX:.0f} nT")
    return hh * 3600 + mm * 60 + ss, f, int(m.group(5))


def day_time_near(seconds_of_day: float, near: datetime) -> datetime:
    """The UTC datetime with this time of day closest to ``near`` (handles midnight roll-over)."""
    near = near.astimezone(UTC)
    midnight = near.replace(hour=0, minute=0, second=0, microsecond=0)
    best = None
    for day in (-1, 0, 1):
        cand = midnight + timedelta(days=day, seconds=seconds_of_day)
        if best is None or abs(cand - near) < abs(best - near):
            best = cand
    assert best is not None
    return best


# --------------------------------------------------------------------------- Modbus registers

REGISTER_TYPES = {"int16": 1, "uint16": 1, "int32": 2, "uint32": 2, "float32": 2}
_STRUCT = {"int16": "h", "uint16": "H", "int32": "i", "uint32": "I", "float32": "f"}


@dataclass(frozen=True)
class RegisterField:
    """One named value: ``value = raw * scale + offset`` in ``unit``."""

    name: str
    address: int
    type: str = "float32"
    scale: float = 1.0
    offset: float = 0.0
    unit: str = "nT"

    @property
    def width(self) -> int:
        return REGISTER_TYPES[self.type]


@dataclass(frozen=True)
class RegisterMap:
    """A Modbus register map: which table, word/byte order and the fields.

    ``time_fields`` optionally names the fields holding the instrument time (POSIX seconds and
    milliseconds, e.g. ``("time_s", "time_ms")``); ``counter_field`` a sample counter that tells
    a new sample from a repeated one.  Neither appears in the sample values.
    """

    name: str
    fields: tuple[RegisterField, ...]
    table: str = "input"
    word_order: str = "big"
    byte_order: str = "big"
    device_id: int = 1
    time_fields: tuple[str, str] | None = None
    counter_field: str | None = None

    def span(self) -> tuple[int, int]:
        """(first address, number of registers) covering all fields."""
        start = min(f.address for f in self.fields)
        end = max(f.address + f.width for f in self.fields)
        return start, end - start

    def value_fields(self) -> list[RegisterField]:
        skip = set(self.time_fields or ()) | {self.counter_field}
        return [f for f in self.fields if f.name not in skip]


def _to_words(fld: RegisterField, raw: float | int, rmap: RegisterMap) -> list[int]:
    code = _STRUCT[fld.type]
    if code != "f":
        raw = int(round(raw))
    data = struct.pack(">" + code, raw)
    words = [data[i : i + 2] for i in range(0, len(data), 2)]
    if rmap.byte_order == "little":
        words = [w[::-1] for w in words]
    if rmap.word_order == "little":
        words = words[::-1]
    return [int.from_bytes(w, "big") for w in words]


def _from_words(fld: RegisterField, words: Sequence[int], rmap: RegisterMap) -> float:
    ws = [int(w).to_bytes(2, "big") for w in words]
    if rmap.word_order == "little":
        ws = ws[::-1]
    if rmap.byte_order == "little":
        ws = [w[::-1] for w in ws]
    (raw,) = struct.unpack(">" + _STRUCT[fld.type], b"".join(ws))
    return float(raw)


def encode_registers(rmap: RegisterMap, values: Mapping[str, float]) -> list[int]:
    """Register words (span of the map, unused registers 0) for the values (physical units)."""
    start, count = rmap.span()
    regs = [0] * count
    for fld in rmap.fields:
        if fld.name not in values:
            continue
        raw = (values[fld.name] - fld.offset) / fld.scale
        if fld.type != "float32":
            lo, hi = _int_range(fld.type)
            if not lo <= round(raw) <= hi:
                raise ValueError(f"{fld.name}={values[fld.name]} does not fit {fld.type}")
        i = fld.address - start
        regs[i : i + fld.width] = _to_words(fld, raw, rmap)
    return regs


def _int_range(type_: str) -> tuple[int, int]:
    bits = 16 if type_.endswith("16") else 32
    if type_.startswith("u"):
        return 0, 2**bits - 1
    return -(2 ** (bits - 1)), 2 ** (bits - 1) - 1


def decode_registers(rmap: RegisterMap, regs: Sequence[int], start: int | None = None) -> dict:
    """Values (physical units) of every field from the registers read from ``start``."""
    first, count = rmap.span()
    start = first if start is None else start
    out: dict[str, float] = {}
    for fld in rmap.fields:
        i = fld.address - start
        if i < 0 or i + fld.width > len(regs):
            raise ProtocolError(f"register {fld.address} ({fld.name}) not in the {len(regs)} registers read")
        words = regs[i : i + fld.width]
        if any(not 0 <= int(w) <= 0xFFFF for w in words):
            raise ProtocolError(f"register {fld.address} ({fld.name}) is not a 16-bit word")
        raw = _from_words(fld, words, rmap)
        if not math.isfinite(raw):
            raise ProtocolError(f"register {fld.address} ({fld.name}) holds {raw}")
        out[fld.name] = raw * fld.scale + fld.offset
    return out
