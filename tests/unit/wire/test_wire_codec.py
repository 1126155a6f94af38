"""Encoding ``application/protobuf;<message name>``; malformed or mistyped payloads refused."""

import pytest
import zenoh

from uavoran.wire import codec
from uavoran.wire.errors import RemoteError, WireError
from uavoran.wire.messages import Error, Mission, Point2, Telemetry


def test_encode_sets_protobuf_encoding_with_the_message_name() -> None:
    data, encoding = codec.encode(Telemetry(uav_id="u1", step=3, x_m=10.0))
    assert encoding == zenoh.Encoding.APPLICATION_PROTOBUF.with_schema("uavoran.v1.Telemetry")
    assert str(encoding) == "application/protobuf;uavoran.v1.Telemetry"
    assert codec.decode(Telemetry, zenoh.ZBytes(data), encoding).x_m == 10.0


def test_round_trip_of_nested_fields() -> None:
    mission = Mission(mission_id="x1", users=[Point2(x_m=1.0, y_m=2.0)], finetune_episodes=5)
    data, encoding = codec.encode(mission)
    back = codec.decode(Mission, data, str(encoding))
    assert back == mission
    assert not back.HasField("target")


def test_wrong_schema_is_refused() -> None:
    data, encoding = codec.encode(Mission(mission_id="x1"))
    with pytest.raises(WireError, match=r"wrong encoding .*uavoran\.v1\.Mission.*Telemetry"):
        codec.decode(Telemetry, data, encoding)
    with pytest.raises(WireError, match="wrong encoding"):
        codec.decode(Telemetry, data, zenoh.Encoding.APPLICATION_PROTOBUF)
    with pytest.raises(WireError, match="wrong encoding"):
        codec.decode(Telemetry, data, None)


def test_malformed_bytes_and_missing_payload_are_refused() -> None:
    encoding = codec.encoding_of(Telemetry)
    with pytest.raises(WireError, match=r"malformed uavoran\.v1\.Telemetry payload"):
        codec.decode(Telemetry, b"\xff\xff\xff\xff", encoding)
    with pytest.raises(WireError, match="no payload"):
        codec.decode(Telemetry, None, encoding)


def test_error_replies_become_remote_errors() -> None:
    data, encoding = codec.encode(codec.error(Error.CODE_NOT_FOUND, "no such model", "k/1"))
    exc = codec.remote_error(zenoh.ZBytes(data), encoding)
    assert isinstance(exc, RemoteError)
    assert (exc.code, exc.code_name, exc.reason, exc.key_expr) == (
        Error.CODE_NOT_FOUND,
        "CODE_NOT_FOUND",
        "no such model",
        "k/1",
    )
    plain = codec.remote_error(zenoh.ZBytes(b"boom"), zenoh.Encoding.TEXT_PLAIN)
    assert plain.code == Error.CODE_UNSPECIFIED and plain.reason == "boom"
