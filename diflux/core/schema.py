"""A small declarative validation layer for mappings read from YAML/JSON.

A :class:`Schema` lists its :class:`Key` s, each with a parser (a function from the raw value to
the checked one, raising :class:`Invalid` with what is wrong) and a default; :meth:`Schema.load`
refuses a value that is not a mapping and unknown keys, and raises one
:class:`~diflux.errors.InputError` naming the file (``source``), the place (``where``, e.g.
``position 3``), the key and the fix (an unknown key with the known one it resembles).
Parsers for the common cases: :func:`number` (with its unit and range), :func:`integer`,
:func:`text`, :func:`choice`, :func:`flag`, :func:`angle` (a circle reading in deg, gon or
D°M'S"), :func:`converted` (any conversion that raises ValueError, e.g. an ISO 8601 time),
:func:`listof`, :func:`raw_list` and :func:`anything`; a key whose default is :data:`OMIT` is left
out of the result when it is not given.  Checks that tie several keys together (the face
against the vertical circle, times in order) stay with the loader that knows them.

:class:`Section` is the same layer for the nested YAML profiles (station register, instruments,
register maps, simulator): a cursor on one mapping whose typed getters (:meth:`Section.text`,
:meth:`Section.num`, :meth:`Section.int`, :meth:`Section.flag`, :meth:`Section.items`) raise one
InputError naming the file and the dotted key (``instruments.fluxgate.latency: must be a number,
got 'soon'``); the loaders turn its values into frozen dataclasses.

Why not a schema library: the messages must name the file, the key and the fix in the words of
the observatory (units, ranges) -- a few parsers here do that in ~100 lines with no dependency.
"""

from __future__ import annotations

import difflib
import functools
import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from diflux.core.angles import FULL_CIRCLE, TO_DEG, to_degrees
from diflux.errors import InputError, clip

Parser = Callable[[Any], Any]

#: Marks a key without a default (it must be given).
REQUIRED: Any = object()
#: Marks a key left out of :meth:`Schema.load`'s result when it is not given (no default).
OMIT: Any = object()


class Invalid(ValueError):
    """A value is not valid; the message says what is wrong and what would be right."""


@dataclass(frozen=True)
class Key:
    """One key of a mapping: its parser and its default (``REQUIRED``: must be given)."""

    name: str
    parse: Parser
    default: Any = None
    missing: str = ""  # the message when a required key is absent (default: "'name' is missing")


@dataclass(frozen=True)
class Schema:
    """The keys of a mapping; ``example`` shows a valid one in the message for a non-mapping."""

    keys: tuple[Key, ...]
    example: str = ""
    open: bool = False  # other keys are allowed (and ignored), e.g. those of newer versions

    @functools.cached_property
    def names(self) -> frozenset[str]:
        """The known keys."""
        return frozenset(k.name for k in self.keys)

    def load(self, data: Any, source: str | None, where: str | None = None) -> dict[str, Any]:
        """The checked values of ``data`` by key (defaults filled in); one InputError otherwise.

        A key given as None counts as not given."""
        if not isinstance(data, Mapping):
            like = f" like {self.example}" if self.example else ""
            raise InputError(f"must be a mapping{like}, not {_short(data)}", source, where)
        if not self.open and not self.names.issuperset(data):
            raise InputError(unknown_keys(set(data) - self.names, self.names), source, where)
        out: dict[str, Any] = {}
        get = data.get
        for name, parse, default, missing in self._plan:
            value = get(name)
            if value is None:
                if default is REQUIRED:
                    raise InputError(missing or f"{name!r} is missing", source, where)
                if default is not OMIT:
                    out[name] = default
                continue
            try:
                out[name] = parse(value)
            except Invalid as err:
                raise InputError(str(err), source, where) from None
        return out

    @functools.cached_property
    def _plan(self) -> tuple[tuple[str, Parser, Any, str], ...]:
        return tuple((k.name, k.parse, k.default, k.missing) for k in self.keys)


def unknown_keys(unknown: Iterable[Any], known: Iterable[str]) -> str:
    """The message for keys not in ``known``: their names, and the known key that the first
    resembles (``unknown key 'readingz' (did you mean 'readings'?)``)."""
    names = sorted(map(str, unknown))
    listed = ", ".join(clip(n) for n in names[:5]) + (", ..." if len(names) > 5 else "")
    close = difflib.get_close_matches(names[0], sorted(known), n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    return f"unknown key{'s' if len(names) > 1 else ''} {listed}{hint}"


_ANY: Any = ...  # marks a Section getter without a default (the key must be given)


class Section:
    """Typed access to one mapping of a YAML profile; errors name the file and the dotted key.

    ``source`` is the file (its label), ``where`` the dotted path of this mapping in it (e.g.
    ``instruments.fluxgate``).  Getters without a default raise ``<where>.<key>: missing``.
    """

    def __init__(self, data: Any, source: str, where: str):
        if not isinstance(data, Mapping):
            raise InputError(f"must be a mapping, got {show(data)}", source=source, where=where)
        self.data, self.source, self.where = data, source, where

    def err(self, key: str | None, msg: str) -> InputError:
        """An InputError at ``key`` of this mapping (at the mapping itself for None)."""
        return InputError(msg, source=self.source, where=f"{self.where}.{key}" if key else self.where)

    def has(self, key: str) -> bool:
        """Whether ``key`` is given."""
        return key in self.data

    def sub(self, key: str) -> Section:
        """The mapping at ``key`` (which must be given)."""
        if key not in self.data:
            raise self.err(key, "missing")
        return Section(self.data[key], self.source, f"{self.where}.{key}")

    def unknown(self, allowed: Iterable[str]) -> None:
        """Refuse keys not in ``allowed`` (the message lists them)."""
        allowed = set(allowed)
        extra = sorted(str(k) for k in set(self.data) - allowed)
        if extra:
            raise self.err(extra[0], f"unknown key (allowed: {', '.join(sorted(allowed))})")

    def _given(self, key: str, default: Any) -> bool:
        if key in self.data:
            return True
        if default is _ANY:
            raise self.err(key, "missing")
        return False

    def text(
        self, key: str, default: Any = _ANY, choices: tuple[str, ...] | None = None, *, numbers: bool = False
    ) -> Any:
        """A non-empty text (one of ``choices`` if given; numbers turned to text if ``numbers``)."""
        if not self._given(key, default):
            return default
        v = self.data[key]
        if numbers and isinstance(v, int | float) and not isinstance(v, bool):
            v = str(v)
        if not isinstance(v, str) or not v:
            raise self.err(key, f"must be a text, got {show(v)}")
        if choices and v not in choices:
            raise self.err(key, f"must be one of {', '.join(choices)} (got {v!r})")
        return v

    def num(self, key: str, default: Any = _ANY, lo: float = -math.inf, hi: float = math.inf) -> Any:
        """A finite number in [lo, hi] (as float)."""
        if not self._given(key, default):
            return default
        v = self.data[key]
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise self.err(key, f"must be a number, got {show(v)}")
        if not lo <= v <= hi:
            raise self.err(key, f"must be in {lo}..{hi} (got {v})")
        return float(v)

    def int(self, key: str, default: Any = _ANY, lo: float = -math.inf, hi: float = math.inf) -> Any:
        """A whole number in [lo, hi]."""
        v = self.num(key, default, lo, hi)
        if v is default:
            return v
        if v != int(v):
            raise self.err(key, f"must be a whole number (got {v})")
        return int(v)

    def flag(self, key: str, default: bool = False) -> bool:
        """true or false."""
        v = self.data.get(key, default)
        if not isinstance(v, bool):
            raise self.err(key, f"must be true or false, got {show(v)}")
        return v

    def items(self, key: str) -> list[Section]:
        """The mappings of a list at ``key`` (a single mapping counts as a list of one)."""
        v = self.data.get(key)
        if v is None:
            return []
        v = [v] if isinstance(v, Mapping) else v
        if not isinstance(v, list):
            raise self.err(key, f"must be a list of mappings, got {show(v)}")
        return [Section(x, self.source, f"{self.where}.{key}[{j}]") for j, x in enumerate(v)]


def show(v: Any) -> str:
    """A value as the messages quote it (its repr, cut to 40 characters)."""
    text = repr(v)
    return text if len(text) <= 40 else text[:37] + "..."


def finite_number(value: Any, source: str | None, where: str | None, what: str = "") -> float:
    """A finite number from a file's text or value; one InputError naming the file, the place
    and the quantity (``what``) otherwise."""
    name = f"{what} " if what else ""
    try:
        if isinstance(value, bool):
            raise TypeError
        x = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name}{value!r} is not a number", source=source, where=where) from None
    if not math.isfinite(x):
        raise InputError(f"{name}{value!r} is not finite", source=source, where=where)
    return x


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def number(
    name: str, lo: float = -math.inf, hi: float = math.inf, unit: str = "", *, text_ok: bool = False
) -> Parser:
    """A finite number within [lo, hi] (``unit`` named in the message); with ``text_ok`` also
    a number written as text (``"1.5"``, as a YAML file may quote it)."""
    in_unit = f" ({unit})" if unit else ""

    def parse(v: Any) -> float:
        if type(v) is float or type(v) is int:  # the common case first
            x = v
        elif (
            isinstance(v, bool)
            or not isinstance(v, int | float | str)
            or (isinstance(v, str) and not text_ok)
        ):
            raise Invalid(f"{name} must be a number{in_unit}, not {_short(v)}")
        else:
            try:
                x = float(v)
            except (ValueError, OverflowError):
                raise Invalid(f"{name} must be a number{in_unit}, not {_short(v)}") from None
        if not math.isfinite(x):
            raise Invalid(f"{name} must be a finite number{in_unit}, not {_short(v)}")
        if not lo <= x <= hi:
            raise Invalid(f"{name} = {x:g}{f' {unit}' if unit else ''} is out of range ({lo:g} to {hi:g})")
        return float(x)

    return parse


def angle(name: str, unit: str) -> Parser:
    """A circle reading in ``unit`` (deg, gon or dms: D°M'S" text or decimal degrees) as
    degrees, within the full circle of its unit (0 to 360 deg, 0 to 400 gon)."""
    full, factor = FULL_CIRCLE[unit], TO_DEG[unit]
    shown = "gon" if unit == "gon" else "deg"

    def parse(v: Any) -> float:
        if (type(v) is float or type(v) is int) and 0 <= v <= full:  # the common case first
            return v * factor
        if isinstance(v, bool) or v is None or isinstance(v, list | dict):
            raise Invalid(f"{name} = {clip(v)} is not an angle")
        try:
            deg = to_degrees(v, unit)
        except ValueError as e:
            raise Invalid(f"{name}: {e}") from None
        if not 0 <= deg / factor <= full:
            raise Invalid(f"{name} = {clip(v)} is out of range 0 .. {full:g} {shown}")
        return deg

    return parse


def converted(name: str, convert: Callable[[Any], Any], expected: str) -> Parser:
    """``convert(value)``; its ValueError becomes ``<name> <value> is not <expected>`` (e.g.
    ``time 'yesterday' is not ISO 8601 (e.g. 2018-08-29T07:42:00Z)``)."""

    def parse(v: Any) -> Any:
        try:
            return convert(v)
        except (ValueError, TypeError, OverflowError):
            raise Invalid(f"{name} {clip(v)} is not {expected}") from None

    return parse


def anything(v: Any) -> Any:
    """Any value, unchecked (free text, notes and mappings for other tools)."""
    return v


def raw_list(name: str) -> Parser:
    """A non-empty list, its items unchecked (the caller checks each and names it)."""

    def parse(v: Any) -> list[Any]:
        if type(v) is not list or not v:
            raise Invalid(f"{name!r} must be a non-empty list")
        return v

    return parse


def integer(name: str, lo: int, hi: int) -> Parser:
    """A whole number within [lo, hi]."""

    def parse(v: Any) -> int:
        if isinstance(v, bool) or not isinstance(v, int):
            raise Invalid(f"{name} must be a whole number, not {_short(v)}")
        if not lo <= v <= hi:
            raise Invalid(f"{name} = {v} is out of range ({lo} to {hi})")
        return v

    return parse


def text(name: str, max_len: int = 200) -> Parser:
    """A string (numbers are turned into their text), at most ``max_len`` characters."""

    def parse(v: Any) -> str:
        if isinstance(v, bool) or not isinstance(v, str | int | float):
            raise Invalid(f"{name} must be text, not {_short(v)}")
        s = str(v)
        if len(s) > max_len:
            raise Invalid(f"{name} is longer than {max_len} characters")
        return s

    return parse


def choice(name: str, options: Iterable[str]) -> Parser:
    """One of ``options`` (compared as text)."""
    opts = tuple(options)

    def parse(v: Any) -> str:
        s = str(v)
        if s not in opts:
            listed = " or ".join(
                [", ".join(map(repr, opts[:-1])), repr(opts[-1])] if len(opts) > 1 else map(repr, opts)
            )
            raise Invalid(f"{name} must be {listed}, not {_short(v)}")
        return s

    return parse


def flag(name: str) -> Parser:
    """true or false."""

    def parse(v: Any) -> bool:
        if not isinstance(v, bool):
            raise Invalid(f"{name} = {_short(v)} must be true or false")
        return v

    return parse


def listof(name: str, item: Callable[[Any, int], Any], *, non_empty: bool = True) -> Parser:
    """A list whose items are parsed by ``item(value, k)`` (``k`` 1-based, for the message)."""

    def parse(v: Any) -> list[Any]:
        if not isinstance(v, list) or (non_empty and not v):
            raise Invalid(f"{name!r} must be a non-empty list")
        return [item(x, k) for k, x in enumerate(v, start=1)]

    return parse


__all__ = [
    "OMIT",
    "REQUIRED",
    "Invalid",
    "Key",
    "Schema",
    "Section",
    "angle",
    "anything",
    "choice",
    "converted",
    "finite_number",
    "flag",
    "integer",
    "listof",
    "number",
    "raw_list",
    "show",
    "text",
    "unknown_keys",
]
