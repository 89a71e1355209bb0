"""What ``zenfleet echo`` prints for one sample: the message its key carries, as JSON (pure).

Each key of the protocol names its message type (docs/protocol.md); the payload is decoded
and validated by that type's own decoder, so ``echo`` shows exactly what a zenfleet process
would accept. A payload that does not decode is never fatal: the line says why and shows the
first bytes raw. Keys outside the protocol are shown as free-form msgpack (or JSON) maps.
"""

from __future__ import annotations

import base64
import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Final

from zenfleet_protocol import keys
from zenfleet_protocol.messages import (
    AgentEvent,
    AgentState,
    Command,
    CommandReply,
    LogChunk,
    ProtocolError,
    SensorPacket,
    WheelCommand,
    WorldInfo,
    WorldState,
    decode_data,
)

#: How many payload bytes an undecodable sample shows (hex).
RAW_BYTES_SHOWN: Final = 48

Decoder = Callable[[bytes], dict[str, Any]]

_AGENT_TOPICS: Final[dict[str, tuple[str, Decoder]]] = {
    "sensors": ("sensors", lambda p: SensorPacket.decode(p)._to_wire()),
    "wheels": ("wheels", lambda p: WheelCommand.decode(p)._to_wire()),
    "state": ("state", lambda p: AgentState.decode(p)._to_wire()),
    "events": ("event", lambda p: AgentEvent.decode(p)._to_wire()),
}


@dataclass(frozen=True, slots=True)
class Decoded:
    """One sample as ``echo`` shows it: its ``key``, the message ``type`` its key names,
    the decoded ``message`` (None when it did not decode), else the ``error`` and the first
    bytes ``raw_hex`` of the payload, which was ``size`` bytes long."""

    key: str
    type: str
    message: dict[str, Any] | None
    size: int
    error: str | None = None
    raw_hex: str | None = None

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {"key": self.key, "type": self.type, "bytes": self.size}
        if self.error is None:
            out["message"] = self.message
        else:
            out["error"] = self.error
            out["raw_hex"] = self.raw_hex
        return out

    def json_line(self) -> str:
        """The ``--json`` line: one JSON object."""
        return dumps(self.to_json())

    def text_line(self) -> str:
        """The default line: ``KEY TYPE {message}``, or ``KEY TYPE error: … raw …``."""
        if self.error is None:
            return f"{self.key} {self.type} {dumps(self.message)}"
        return f"{self.key} {self.type} error: {self.error}; raw {self.size} bytes: {self.raw_hex}"


def message_type(key: str) -> tuple[str, Decoder]:
    """The name and the decoder of the message that ``key`` carries."""
    if key == keys.WORLD_STATE:
        return "world-state", lambda p: WorldState.decode(p)._to_wire()
    if key == keys.WORLD_INFO:
        return "world-info", lambda p: WorldInfo.decode(p)._to_wire()
    if "/@ctl/" in key:
        verb = key.rpartition("/@ctl/")[2]
        return f"command {verb[:32]}", lambda p: _command(verb, p)
    if key.endswith("/@log"):
        return "log-chunk", lambda p: LogChunk.decode(p)._to_wire()
    parts = key.split("/")
    if len(parts) == 4 and parts[:2] == [keys.ROOT, "agent"] and parts[3] in _AGENT_TOPICS:
        return _AGENT_TOPICS[parts[3]]
    return "data", lambda p: decode_data(p, key[:120])


def reply_type(key: str) -> tuple[str, Decoder]:
    """The name and decoder of a reply to a query on ``key`` (a command's reply is an ack)."""
    if "/@ctl/" in key:
        return "reply", lambda p: CommandReply.decode(p)._to_wire()
    return message_type(key)


def _command(verb: str, payload: bytes) -> dict[str, Any]:
    command = Command.decode(verb, payload)
    return {"verb": command.verb, "args": command.args}


def decode_sample(key: str, payload: bytes, *, reply: bool = False) -> Decoded:
    """Decode ``payload`` as the message ``key`` carries; never raises."""
    name, decoder = reply_type(key) if reply else message_type(key)
    try:
        message = decoder(payload)
        dumps(message)  # what cannot be shown as JSON is refused here, not when printing
    except (ProtocolError, ValueError, TypeError, RecursionError) as exc:
        reason = " ".join(str(exc).split())[:300] or type(exc).__name__
        raw = payload[:RAW_BYTES_SHOWN].hex() + ("…" if len(payload) > RAW_BYTES_SHOWN else "")
        return Decoded(key, name, None, len(payload), error=reason, raw_hex=raw)
    return Decoded(key, name, message, len(payload))


def _jsonable(value: object) -> object:
    if isinstance(value, bytes | bytearray | memoryview):
        return {"base64": base64.b64encode(bytes(value)).decode("ascii")}
    raise TypeError(f"cannot show a {type(value).__name__} as JSON")


def _finite(value: object) -> object:
    """``value`` with every non-finite float as its name (JSON has no NaN or infinity)."""
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    if isinstance(value, dict):
        return {str(k): _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    return value


def dumps(value: object) -> str:
    """Compact JSON on one line (bytes as base64, NaN and infinities as strings)."""
    return json.dumps(_finite(value), separators=(",", ":"), default=_jsonable, allow_nan=False)
