"""Key expressions: the table of docs/wire.md ("Key expressions"), ids checked, keys parsed
back."""

import pytest
import zenoh

from uavoran.wire import keys
from uavoran.wire.errors import WireError

# docs/wire.md's table of keys, the one place the tests spell them.
CONTRACT = [
    (keys.uav_telemetry("u1"), "oran/v1/uav/u1/telemetry"),
    (keys.uav_mission("u1"), "oran/v1/uav/u1/mission"),
    (keys.uav_mission_result("u1"), "oran/v1/uav/u1/mission/result"),
    (keys.uav_alive("u1"), "oran/v1/uav/u1/alive"),
    (keys.sdl_model("m-1"), "oran/v1/sdl/models/m-1"),
    (keys.sdl_upload_any(), "oran/v1/sdl/upload/**"),
    (keys.sdl_radiomap("base"), "oran/v1/sdl/radiomaps/base"),
    (keys.sdl_scenario("ottawa"), "oran/v1/sdl/scenarios/ottawa"),
    (keys.registry_events(), "oran/v1/registry/events"),
    (keys.xapp_action(), "oran/v1/xapp/action"),
]


@pytest.mark.parametrize(("built", "expected"), CONTRACT)
def test_keys_follow_the_architecture(built: str, expected: str) -> None:
    assert built == expected
    zenoh.KeyExpr(built)  # a valid Zenoh key expression


def test_every_upload_kind_is_under_the_upload_queryable() -> None:
    pattern = zenoh.KeyExpr(keys.sdl_upload_any())
    for kind in keys.UploadKind:
        key = keys.sdl_upload(kind)
        assert pattern.includes(zenoh.KeyExpr(key))
        assert keys.upload_kind_of(key) is kind


def test_wildcards_make_subscription_patterns() -> None:
    pattern = zenoh.KeyExpr(keys.uav_telemetry(keys.ANY))
    assert pattern.includes(zenoh.KeyExpr(keys.uav_telemetry("uav-7")))
    assert not pattern.intersects(zenoh.KeyExpr(keys.uav_mission("uav-7")))
    mission = zenoh.KeyExpr(keys.uav_mission(keys.ANY))
    assert not mission.intersects(zenoh.KeyExpr(keys.uav_mission_result("uav-7")))


def test_latest_model_selector_carries_scenario_and_weights() -> None:
    selector = zenoh.Selector(keys.sdl_model_latest("env1", weights=False))
    assert keys.model_id_of(str(selector.key_expr)) == keys.LATEST
    assert selector.parameters.get(keys.SCENARIO_PARAM) == "env1"
    assert selector.parameters.get(keys.WEIGHTS_PARAM) == "false"
    assert zenoh.Selector(keys.sdl_model_latest()).parameters.get(keys.SCENARIO_PARAM) is None
    metadata = zenoh.Selector(keys.sdl_model("m1", weights=False))
    assert metadata.parameters.get(keys.WEIGHTS_PARAM) == "false"


def test_keys_parse_back() -> None:
    assert keys.uav_id_of(keys.uav_mission_result("u9")) == "u9"
    assert keys.model_id_of(keys.sdl_model("abc")) == "abc"
    assert keys.scenario_of(keys.sdl_radiomap("env2")) == "env2"
    assert keys.scenario_of(keys.sdl_scenario("ottawa")) == "ottawa"
    pattern = zenoh.KeyExpr(keys.sdl_scenario(keys.ANY))
    assert pattern.includes(zenoh.KeyExpr(keys.sdl_scenario("ottawa")))


@pytest.mark.parametrize(
    "bad",
    ["", "a/b", "a*", "$x", "a?b", "a#", "a b", ".", "..", "a\x00b", "\x1b[2J", "a\x7f", "@a", "@"],
)
def test_bad_ids_are_refused(bad: str) -> None:
    with pytest.raises(WireError, match="invalid uav id"):
        keys.uav_telemetry(bad)


def test_latest_is_reserved_and_foreign_keys_do_not_parse() -> None:
    with pytest.raises(WireError, match="reserved"):
        keys.sdl_model(keys.LATEST)
    with pytest.raises(WireError, match="not an upload key"):
        keys.upload_kind_of(keys.sdl_upload(keys.UploadKind.MODELS) + "/extra")
    with pytest.raises(WireError, match="not a UAV key"):
        keys.uav_id_of(keys.registry_events())
    with pytest.raises(WireError, match="invalid model id"):
        keys.model_id_of(keys.sdl_model(keys.ANY))
