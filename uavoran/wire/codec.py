"""Protobuf payloads on Zenoh: encoding ``application/protobuf;<message full name>``.

A sender states the message type in the encoding's schema (``Encoding.APPLICATION_PROTOBUF
.with_schema("uavoran.v1.Telemetry")``); a receiver checks it before parsing, so a payload of
the wrong type is refused with a clear :class:`WireError` instead of parsing into garbage.
"""

from __future__ import annotations

from typing import Any, TypeVar

import zenoh
from google.protobuf.message import DecodeError, Message

from uavoran.wire.errors import RemoteError, WireError
from uavoran.wire.messages import Error

M = TypeVar("M", bound=Message)


def schema_of(message_type: type[Message] | Message) -> str:
    """The schema of a message type: its full protobuf name, e.g. ``uavoran.v1.Telemetry``."""
    return message_type.DESCRIPTOR.full_name


def encoding_of(message_type: type[Message] | Message) -> zenoh.Encoding:
    """``application/protobuf`` with the message's full name as schema."""
    return zenoh.Encoding.APPLICATION_PROTOBUF.with_schema(schema_of(message_type))


def encode(message: Message) -> tuple[bytes, zenoh.Encoding]:
    """The payload bytes and the Zenoh encoding of ``message``."""
    return message.SerializeToString(), encoding_of(message)


def parse(message_type: type[M], data: bytes) -> M:
    """Parse protobuf bytes (no encoding to check); a :class:`WireError` if malformed."""
    message = message_type()
    try:
        message.ParseFromString(data)
    except DecodeError as exc:
        raise WireError(f"malformed {schema_of(message_type)} payload: {exc}") from exc
    return message


def check_encoding(message_type: type[Message], encoding: zenoh.Encoding | str | None) -> None:
    """A :class:`WireError` unless ``encoding`` is ``application/protobuf;<full name>``."""
    expected = str(encoding_of(message_type))
    if str(encoding) != expected:
        raise WireError(f"wrong encoding {str(encoding)!r}: expected {expected!r}")


def decode(
    message_type: type[M],
    payload: zenoh.ZBytes | bytes | None,
    encoding: zenoh.Encoding | str | None,
) -> M:
    """Decode a Zenoh payload, first checking that its encoding names ``message_type``.

    Raises:
        WireError: no payload, an encoding other than ``application/protobuf;<full name>``,
            or bytes that are not a valid message of that type.
    """
    if payload is None:
        raise WireError(f"no payload: expected {encoding_of(message_type)}")
    check_encoding(message_type, encoding)
    data = payload.to_bytes() if isinstance(payload, zenoh.ZBytes) else bytes(payload)
    return parse(message_type, data)


def put(session: zenoh.Session, key_expr: str, message: Message, **options: Any) -> None:
    """Publish ``message`` on ``key_expr`` (``options``: ``zenoh.Session.put`` keywords).

    Congestion control defaults to ``BLOCK``: a mission, a status or a result must not be
    dropped when the transmission queue is full (Zenoh's default, ``DROP``, would drop it
    behind a burst of telemetry)."""
    data, encoding = encode(message)
    options.setdefault("congestion_control", zenoh.CongestionControl.BLOCK)
    session.put(key_expr, data, encoding=encoding, **options)


def reply(query: zenoh.Query, message: Message) -> None:
    """Answer ``query`` with ``message`` on the query's own key expression."""
    data, encoding = encode(message)
    query.reply(query.key_expr, data, encoding=encoding)


def error(code: Error.Code, message: str, key_expr: str = "") -> Error:
    """An ``uavoran.v1.Error`` (``code``: an ``Error.CODE_*`` value)."""
    return Error(code=code, message=message, key_expr=key_expr)


def reply_error(query: zenoh.Query, code: Error.Code, message: str) -> None:
    """Answer ``query`` with an error reply carrying an ``uavoran.v1.Error``."""
    data, encoding = encode(error(code, message, str(query.key_expr)))
    query.reply_err(data, encoding=encoding)


def remote_error(payload: zenoh.ZBytes, encoding: zenoh.Encoding) -> RemoteError:
    """The :class:`RemoteError` of an error reply (also of one not carrying an ``Error``)."""
    try:
        err = decode(Error, payload, encoding)
    except WireError:
        text = payload.to_bytes().decode("utf-8", errors="replace")
        return RemoteError(Error.CODE_UNSPECIFIED, "CODE_UNSPECIFIED", text, "")
    return RemoteError(err.code, Error.Code.Name(err.code), err.message, err.key_expr)


def to_dict(message: Message) -> dict:
    """``message`` as a JSON-able dict (protobuf's JSON mapping, proto field names, every
    field present), non-finite float fields as ``None`` where protobuf would write the
    strings ``"NaN"`` or ``"Infinity"``."""
    from google.protobuf.descriptor import FieldDescriptor
    from google.protobuf.json_format import MessageToDict

    data = MessageToDict(
        message, preserving_proto_field_name=True, always_print_fields_with_no_presence=True
    )
    floats = (FieldDescriptor.TYPE_FLOAT, FieldDescriptor.TYPE_DOUBLE)
    for field in message.DESCRIPTOR.fields:
        if field.type in floats and data.get(field.name) in ("NaN", "Infinity", "-Infinity"):
            data[field.name] = None
    return data
