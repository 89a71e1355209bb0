"""Private helpers of :mod:`zenfleet_protocol.messages`: bounded unpacking and field checks.

Every check raises :class:`ProtocolError` with one line ``"<where>: <reason>"``, where ``where``
is the dotted path of the offending field (``sensors.pose``, ``world.info.agents.a1.body.radius``,
``event.data.hits[3]``). The value checkers take the value and its path; :class:`Reader` wraps
one received map and offers the same checks by key, so decoders read as a list of fields.
"""

from __future__ import annotations

import math
import re
import sys
from collections.abc import Callable, Collection
from typing import Any, Final, NoReturn, TypeGuard, TypeVar, cast

import msgpack

from zenfleet_protocol.keys import InvalidIdError, validate_agent_id

T = TypeVar("T")

SCHEMA_VERSION: Final = 1

MAX_PAYLOAD_BYTES: Final = 16 * 1024 * 1024
MAX_COUNTER: Final = 2**53  # tick, seq
MAX_COORD: Final = 1e6  # |x|, |y|, |angle|, lengths: m or rad
MAX_WHEEL_SPEED: Final = 1e3  # m/s
MAX_RANGE: Final = 1e4  # m
MAX_FLOAT: Final = sys.float_info.max
MAX_NAME_LEN: Final = 256  # kinds, controller, layer and field names
MAX_LABEL_LEN: Final = 80  # the "other" side of a contact
MAX_TEXT_LEN: Final = 4096  # human-readable errors, string command values
MAX_RANGES: Final = 1024  # sensor readings / sensor angles per body
MAX_ITEMS: Final = 4096  # agents, movers, contacts, obstacles, fields
MAX_DEPTH: Final = 16  # nesting of free-form data
INT_MIN: Final = -(2**63)  # what msgpack can carry
INT_MAX: Final = 2**64 - 1

_MAX_UNPACKED_LEN: Final = 1 << 20  # per string, binary, list or map
_PLAIN_KEY: Final = re.compile(r"[A-Za-z0-9_-]{1,64}")


class ProtocolError(ValueError):
    """A payload that is not a valid zenfleet message (or a message that cannot be encoded).

    The text is one readable line naming the message kind and the field, for example
    ``"sensors.pose: expected 3 finite numbers, got 2"``.
    """


def fail(where: str, reason: str) -> NoReturn:
    raise ProtocolError(f"{where}: {reason}")


def show(value: object) -> str:
    """A short, single-line description of a received value for error messages."""
    if value is None:
        return "nil"
    if isinstance(value, bool):
        return f"boolean {'true' if value else 'false'}"
    if isinstance(value, int):
        return str(value) if abs(value) < 10**30 else f"an integer of {value.bit_length()} bits"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, str):
        return repr(value[:40]) + ("…" if len(value) > 40 else "")
    if is_list(value):
        return f"a list of {len(value)}"
    if isinstance(value, dict):
        return "a map"
    if isinstance(value, bytes | bytearray):
        return f"{len(value)} bytes of binary"
    return f"a value of type {type(value).__name__}"


def is_list(value: object) -> TypeGuard[list[object] | tuple[object, ...]]:
    """A list or a plain tuple (not a named tuple such as ``msgpack.ExtType``)."""
    return isinstance(value, list) or type(value) is tuple


def exc_reason(exc: BaseException) -> str:
    """``"TypeName: message"`` of an exception, on one line and at most ~150 characters."""
    message = " ".join(str(exc).split())[:120]
    return f"{type(exc).__name__}: {message}" if message else type(exc).__name__


def child(where: str, key: object) -> str:
    """The path of ``key`` inside the map at ``where``."""
    if isinstance(key, str) and _PLAIN_KEY.fullmatch(key):
        return f"{where}.{key}"
    return f"{where}[{show(key)}]"


def _interval(lo: float, hi: float, lo_open: bool) -> str:
    low = "" if lo == -MAX_FLOAT else f"{'(' if lo_open else '['}{lo:g}, "
    high = "" if hi == MAX_FLOAT else f"{hi:g}]"
    if low and high:
        return f"in {low}{high}"
    if low:
        return f"{'>' if lo_open else '>='} {lo:g}"
    return f"<= {hi:g}" if high else "finite"


# -- value checkers ---------------------------------------------------------------------------


def integer(value: object, where: str, lo: int = 0, hi: int = MAX_COUNTER) -> int:
    """An int (never a bool) in ``[lo, hi]``."""
    if isinstance(value, bool) or not isinstance(value, int):
        fail(where, f"expected an integer, got {show(value)}")
    if not lo <= value <= hi:
        fail(where, f"expected an integer in [{lo}, {hi}], got {show(value)}")
    return int(value)


def number(
    value: object,
    where: str,
    lo: float = -MAX_FLOAT,
    hi: float = MAX_FLOAT,
    *,
    lo_open: bool = False,
) -> float:
    """A finite int or float (never a bool) in ``[lo, hi]`` (``(lo, hi]`` if ``lo_open``)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        fail(where, f"expected a finite number, got {show(value)}")
    if isinstance(value, float) and not math.isfinite(value):
        fail(where, f"expected a finite number, got {show(value)}")
    if value < lo or value > hi or (lo_open and value == lo):
        fail(where, f"expected a number {_interval(lo, hi, lo_open)}, got {show(value)}")
    return float(value)


def boolean(value: object, where: str) -> bool:
    if not isinstance(value, bool):
        fail(where, f"expected a boolean, got {show(value)}")
    return value


def text(value: object, where: str, max_len: int = MAX_NAME_LEN, *, empty: bool = False) -> str:
    """A str of at most ``max_len`` characters, non-empty unless ``empty``."""
    if not isinstance(value, str):
        fail(where, f"expected a string, got {show(value)}")
    if not value and not empty:
        fail(where, "expected a non-empty string")
    if len(value) > max_len:
        fail(where, f"expected at most {max_len} characters, got {len(value)}")
    return value


def choice(value: object, where: str, choices: Collection[str]) -> str:
    if not isinstance(value, str) or value not in choices:
        fail(where, f"expected one of {', '.join(choices)}, got {show(value)}")
    return value


def ident(value: object, where: str) -> str:
    """An agent id (``keys.validate_agent_id``)."""
    try:
        return validate_agent_id(value)
    except InvalidIdError as exc:
        raise ProtocolError(f"{where}: {exc}") from None


def array(value: object, where: str, max_len: int = MAX_ITEMS) -> list[object] | tuple[object, ...]:
    """A list (or tuple) of at most ``max_len`` items."""
    if not is_list(value):
        fail(where, f"expected a list, got {show(value)}")
    if len(value) > max_len:
        fail(where, f"expected at most {max_len} items, got {len(value)}")
    return value


def vector(value: object, where: str, n: int, bound: float) -> tuple[float, ...]:
    """Exactly ``n`` finite numbers, each with ``|x| <= bound``."""
    if not is_list(value) or len(value) != n:
        got = len(value) if is_list(value) else show(value)
        fail(where, f"expected {n} finite numbers, got {got}")
    return _floats(value, where, -bound, bound)


def vec2(value: object, where: str, bound: float = MAX_COORD) -> tuple[float, float]:
    x, y = vector(value, where, 2, bound)
    return (x, y)


def vec3(value: object, where: str, bound: float = MAX_COORD) -> tuple[float, float, float]:
    x, y, z = vector(value, where, 3, bound)
    return (x, y, z)


def numbers(
    value: object, where: str, max_len: int, lo: float = -MAX_FLOAT, hi: float = MAX_FLOAT
) -> tuple[float, ...]:
    """A list of at most ``max_len`` finite numbers in ``[lo, hi]``, as a tuple."""
    return _floats(array(value, where, max_len), where, lo, hi)


def _floats(
    items: list[object] | tuple[object, ...], where: str, lo: float, hi: float
) -> tuple[float, ...]:
    # Fast path for the common all-float case; the bounds are finite, so NaN and inf fail it.
    if all(type(x) is float and lo <= x <= hi for x in items):
        return cast("tuple[float, ...]", tuple(items))
    return tuple(number(x, f"{where}[{i}]", lo, hi) for i, x in enumerate(items))


def json_value(value: object, where: str, depth: int) -> None:
    """Check a free-form value: nil, bool, 64-bit int, finite float, str, list or map."""
    if value is None or isinstance(value, bool | str):
        return
    if isinstance(value, int):
        integer(value, where, INT_MIN, INT_MAX)
    elif isinstance(value, float):
        number(value, where)
    elif isinstance(value, dict) or is_list(value):
        if depth >= MAX_DEPTH:
            fail(where, f"nested deeper than {MAX_DEPTH} levels")
        if isinstance(value, dict):
            free_map(value, where, depth + 1)
        else:
            for i, item in enumerate(value):
                json_value(item, f"{where}[{i}]", depth + 1)
    else:
        fail(where, f"expected nil, boolean, number, string, list or map, got {show(value)}")


def free_map(value: object, where: str, depth: int = 1) -> dict[str, Any]:
    """A free-form map: str keys, JSON-like values (lists stay lists), nested <= MAX_DEPTH."""
    if not isinstance(value, dict):
        fail(where, f"expected a map, got {show(value)}")
    for key, item in value.items():
        if not isinstance(key, str):
            fail(where, f"expected string keys, got {show(key)}")
        json_value(item, child(where, key), depth)
    return value


# -- maps -------------------------------------------------------------------------------------


class Reader:
    """Typed, path-aware access to the fields of one received map.

    ``noun`` names the entries in "missing ..." errors: ``field`` for messages, ``argument`` for
    command arguments. Unknown keys are ignored (forward compatibility) unless :meth:`only` is
    called.
    """

    __slots__ = ("_map", "_noun", "where")

    def __init__(self, value: object, where: str, noun: str = "field") -> None:
        if not isinstance(value, dict):
            fail(where, f"expected a map, got {show(value)}")
        self._map: dict[Any, Any] = value
        self.where = where
        self._noun = noun

    def path(self, key: str) -> str:
        return f"{self.where}.{key}"

    def __contains__(self, key: str) -> bool:
        return key in self._map

    def has(self, key: str) -> bool:
        """Whether ``key`` is present and not nil."""
        return self._map.get(key) is not None

    def get(self, key: str) -> object:
        """The raw value of a required key."""
        if key not in self._map:
            fail(self.where, f"missing {self._noun} {key!r}")
        return self._map[key]

    def only(self, allowed: Collection[str]) -> None:
        """Refuse every key not in ``allowed``."""
        for key in self._map:
            if key not in allowed:
                fail(self.where, f"unknown {self._noun} {show(key)}")

    # The typed reads below first try the value a well-formed message carries, with no path
    # built and no call made; anything else takes the checker, which names the field.

    def integer(self, key: str, lo: int = 0, hi: int = MAX_COUNTER) -> int:
        value = self._map.get(key)
        if type(value) is int and lo <= value <= hi:
            return value
        return integer(self.get(key), self.path(key), lo, hi)

    def number(
        self, key: str, lo: float = -MAX_FLOAT, hi: float = MAX_FLOAT, *, lo_open: bool = False
    ) -> float:
        value = self._map.get(key)
        # NaN fails both comparisons, and the bounds are finite, so ±inf fails them.
        if type(value) is float and lo <= value <= hi and not (lo_open and value == lo):
            return value
        return number(self.get(key), self.path(key), lo, hi, lo_open=lo_open)

    def boolean(self, key: str) -> bool:
        value = self._map.get(key)
        if type(value) is bool:
            return value
        return boolean(self.get(key), self.path(key))

    def text(self, key: str, max_len: int = MAX_NAME_LEN, *, empty: bool = False) -> str:
        return text(self.get(key), self.path(key), max_len, empty=empty)

    def choice(self, key: str, choices: Collection[str]) -> str:
        return choice(self.get(key), self.path(key), choices)

    def ident(self, key: str) -> str:
        return ident(self.get(key), self.path(key))

    def vec2(self, key: str, bound: float = MAX_COORD) -> tuple[float, float]:
        value = self._map.get(key)
        if type(value) is list and len(value) == 2:
            x, y = value
            if type(x) is float and type(y) is float and -bound <= x <= bound >= y >= -bound:
                return (x, y)
        return vec2(self.get(key), self.path(key), bound)

    def vec3(self, key: str, bound: float = MAX_COORD) -> tuple[float, float, float]:
        value = self._map.get(key)
        if type(value) is list and len(value) == 3:
            x, y, z = value
            if (
                type(x) is float
                and type(y) is float
                and type(z) is float
                and -bound <= x <= bound
                and -bound <= y <= bound
                and -bound <= z <= bound
            ):
                return (x, y, z)
        return vec3(self.get(key), self.path(key), bound)

    def numbers(
        self, key: str, max_len: int, lo: float = -MAX_FLOAT, hi: float = MAX_FLOAT
    ) -> tuple[float, ...]:
        return numbers(self.get(key), self.path(key), max_len, lo, hi)

    def array(self, key: str, max_len: int = MAX_ITEMS) -> list[object] | tuple[object, ...]:
        return array(self.get(key), self.path(key), max_len)

    def free_map(self, key: str) -> dict[str, Any]:
        return free_map(self.get(key), self.path(key))

    def entries(self, key: str, max_len: int = MAX_ITEMS) -> list[tuple[str, object, str]]:
        """``(key, value, path)`` of each entry of the map at ``key``."""
        value = self.get(key)
        where = self.path(key)
        if not isinstance(value, dict):
            fail(where, f"expected a map, got {show(value)}")
        if len(value) > max_len:
            fail(where, f"expected at most {max_len} entries, got {len(value)}")
        return [(k, v, child(where, k)) for k, v in value.items()]

    def items(
        self, key: str, read: Callable[[object, str], T], max_len: int = MAX_ITEMS
    ) -> tuple[T, ...]:
        """Decode each item of the list at ``key`` with ``read(item, path)``, as a tuple."""
        where = self.path(key)
        return tuple(
            read(x, f"{where}[{i}]") for i, x in enumerate(array(self.get(key), where, max_len))
        )

    def rest(self, known: Collection[str]) -> dict[str, Any]:
        """Every entry whose key is not in ``known``, checked as free-form data."""
        return free_map({k: v for k, v in self._map.items() if k not in known}, self.where)

    def nested(self, key: str, read: Callable[[object, str], T]) -> T:
        """Decode the value at ``key`` with ``read(value, path)`` (e.g. ``Enables.from_map``)."""
        return read(self.get(key), self.path(key))


# -- codec ------------------------------------------------------------------------------------


def unpack(payload: object, where: str) -> object:
    """msgpack-decode ``payload`` with size limits; any failure becomes a ProtocolError."""
    if not isinstance(payload, bytes | bytearray | memoryview):
        fail(where, f"expected a bytes payload, got {type(payload).__name__}")
    size = payload.nbytes if isinstance(payload, memoryview) else len(payload)
    if size > MAX_PAYLOAD_BYTES:
        fail(where, f"payload of {size} bytes exceeds {MAX_PAYLOAD_BYTES}")
    if size == 0:
        fail(where, "empty payload")
    limit = min(size, _MAX_UNPACKED_LEN)  # no item is shorter than one byte
    try:
        return msgpack.unpackb(
            payload,
            raw=False,
            strict_map_key=True,
            use_list=True,
            max_str_len=limit,
            max_bin_len=limit,
            max_array_len=limit,
            max_map_len=limit,
            max_ext_len=limit,
        )
    except Exception as exc:  # msgpack raises many types; none may escape
        raise ProtocolError(f"{where}: not valid msgpack ({exc_reason(exc)})") from exc


def open_message(payload: object, where: str) -> Reader:
    """Unpack a message, require a map and the supported schema version ``v``."""
    reader = Reader(unpack(payload, where), where)
    if "v" not in reader:
        fail(where, "missing field 'v' (schema version)")
    version = reader.get("v")
    if isinstance(version, bool) or not isinstance(version, int):
        fail(reader.path("v"), f"expected an integer schema version, got {show(version)}")
    if version != SCHEMA_VERSION:
        fail(
            reader.path("v"),
            f"unsupported schema version {show(version)}, expected {SCHEMA_VERSION}",
        )
    return reader


def guarded(where: str, build: Callable[[], T]) -> T:
    """Run a decoder; a stray exception (a bug, never expected) still surfaces as ProtocolError."""
    try:
        return build()
    except ProtocolError:
        raise
    except (TypeError, ValueError, OverflowError, RecursionError, KeyError, IndexError) as exc:
        raise ProtocolError(f"{where}: malformed message ({exc_reason(exc)})") from exc


def pack(obj: object, where: str) -> bytes:
    """msgpack-encode ``obj`` (bin type on); an unencodable value raises ProtocolError."""
    try:
        packed: bytes = msgpack.packb(obj, use_bin_type=True)
    except (TypeError, ValueError, OverflowError) as exc:
        raise ProtocolError(f"{where}: cannot encode ({exc_reason(exc)})") from exc
    return packed
