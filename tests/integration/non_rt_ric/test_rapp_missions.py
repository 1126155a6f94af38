"""Missions over real Zenoh: the target p* identified from users, an area or the scenario's
target area; the Mission an independent subscriber receives; the status following what the
UAV publishes (MissionStatus, Telemetry, MissionResult), malformed samples dropped; and the
SDL storing the published mission."""

from __future__ import annotations

import time
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
import zenoh

from services.non_rt_ric.core.scenarios import USERS_PER_AREA
from services.shared_data_layer.storage import reads
from tests.support.loopback import collect, wait_until
from tests.support.rapp import Stack, poll, running_stack, stub_model
from uavoran.demand import identify_target
from uavoran.env.config import EnvConfig
from uavoran.env.core import EpisodeSampler
from uavoran.env.scenarios import Area, get_scenario
from uavoran.link import DemandConfig
from uavoran.wire import keys
from uavoran.wire.codec import decode, encoding_of, put
from uavoran.wire.messages import (
    Mission,
    MissionCancel,
    MissionResult,
    MissionStatus,
    Point2,
    Telemetry,
)
from uavoran.wire.query import upload

BASE_ID = "base-stub-1"


@pytest.fixture(scope="module")
def stack(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Stack]:
    """A stack whose registry holds a ``base`` model before the rApp starts, bootstrap on."""

    def register_base(client: zenoh.Session) -> None:
        upload(client, keys.UploadKind.MODELS, stub_model("env2-stub-0", scenario="env2"))
        upload(client, keys.UploadKind.MODELS, stub_model(BASE_ID))

    with running_stack(
        tmp_path_factory.mktemp("missions"), before_rapp=register_base, rapp_bootstrap=True
    ) as running:
        yield running


@pytest.fixture
def received(stack: Stack) -> Iterator[list[Mission]]:
    """Missions published to any UAV, as an independent subscriber decodes them."""
    missions: list[Mission] = []
    subscriber = stack.zenoh.declare_subscriber(
        keys.uav_mission(keys.ANY),
        lambda s: missions.append(decode(Mission, s.payload, s.encoding)),
    )
    yield missions
    subscriber.undeclare()


def post_mission(stack: Stack, body: dict[str, Any]) -> dict[str, Any]:
    answer = stack.http.post("/v1/missions", json=body)
    assert answer.status_code == 202, answer.text
    assert answer.headers["location"] == f"/v1/missions/{answer.json()['mission_id']}"
    return answer.json()


def arrived(missions: list[Mission], mission_id: str) -> Mission:
    assert wait_until(lambda: any(m.mission_id == mission_id for m in missions))
    return next(m for m in missions if m.mission_id == mission_id)


def local_target(scenario: str, users: np.ndarray) -> tuple[float, float]:
    """p* as the library finds it among the environment's candidates (the default)."""
    env = get_scenario(scenario)
    radio_map = env.radio_map()
    candidates = EpisodeSampler(env, radio_map, EnvConfig(scenario=scenario)).candidates_m
    result = identify_target(users, candidates, radio_map.altitude_m, DemandConfig())
    return float(result.target_xy_m[0]), float(result.target_xy_m[1])


def test_no_bootstrap_when_the_registry_holds_models(stack: Stack) -> None:
    assert stack.rapp.bootstrap is not None and stack.rapp.bootstrap.wait(timeout_s=120)
    assert stack.http.get("/v1/trainings").json() == {"trainings": []}


def test_a_mission_with_users_publishes_the_identified_target(
    stack: Stack, received: list[Mission]
) -> None:
    users = np.array([[900.0, 1000.0], [950.0, 1040.0], [1010.0, 980.0], [400.0, 300.0]])
    body = {
        "uav_id": "uav-7",
        "scenario": "env2",
        "users": [{"x_m": x, "y_m": y} for x, y in users],
    }
    accepted = post_mission(stack, body)
    assert accepted["status"] == "published" and accepted["uav_id"] == "uav-7"
    assert accepted["base_model_id"] == BASE_ID  # the latest *base* model, not the newest one
    mission = arrived(received, accepted["mission_id"])
    target = (mission.target.x_m, mission.target.y_m)
    assert target == local_target("env2", users)
    assert target == (accepted["target"]["x_m"], accepted["target"]["y_m"])
    assert accepted["target"]["altitude_m"] == get_scenario("env2").radio_map().altitude_m
    assert [(u.x_m, u.y_m) for u in mission.users] == [tuple(u) for u in users]
    assert not mission.HasField("target_area")
    assert (mission.uav_id, mission.scenario, mission.base_model_id) == ("uav-7", "env2", BASE_ID)
    assert mission.finetune_episodes == 400 and mission.created_unix_ms > 0
    view = stack.http.get(f"/v1/missions/{mission.mission_id}").json()
    assert view["status"] == "published" and view["trajectory_xy_m"] == []
    assert view["users_xy_m"] == users.tolist() and view["result"] is None
    with stack.sdl.sessions() as session:
        assert wait_until(lambda: reads.mission(session, mission.mission_id) is not None)


def test_a_mission_in_an_area_draws_seeded_users_in_it(
    stack: Stack, received: list[Mission]
) -> None:
    area = {"x_min_m": 700.0, "x_max_m": 1100.0, "y_min_m": 600.0, "y_max_m": 900.0}
    body = {"uav_id": "uav-8", "scenario": "env2", "target_area": area, "seed": 5}
    first, again = post_mission(stack, body), post_mission(stack, body)
    other = post_mission(stack, {**body, "seed": 6})
    assert first["target"] == again["target"] != other["target"]
    users = Area(**area).sample(np.random.default_rng(5), (USERS_PER_AREA,))
    assert (first["target"]["x_m"], first["target"]["y_m"]) == local_target("env2", users)
    mission = arrived(received, first["mission_id"])
    assert len(mission.users) == 0
    assert (mission.target_area.x_min_m, mission.target_area.y_max_m) == (700.0, 900.0)


def test_a_mission_without_users_or_area_uses_the_scenario_target_area(
    stack: Stack, received: list[Mission]
) -> None:
    body = {
        "uav_id": "uav-9",
        "scenario": "base",
        "base_model_id": "env2-stub-0",
        "finetune_episodes": 0,
    }
    accepted = post_mission(stack, body)
    mission = arrived(received, accepted["mission_id"])
    area = get_scenario("base").target_area
    assert area.contains(np.array([mission.target.x_m, mission.target.y_m]))
    assert (mission.target_area.x_min_m, mission.target_area.x_max_m) == (
        area.x_min_m,
        area.x_max_m,
    )
    assert (mission.base_model_id, mission.finetune_episodes) == ("env2-stub-0", 0)


def test_an_unknown_base_model_is_422(stack: Stack) -> None:
    body = {"uav_id": "uav-1", "scenario": "base", "base_model_id": "nope"}
    answer = stack.http.post("/v1/missions", json=body)
    assert answer.status_code == 422 and "not stored" in answer.json()["detail"]


def test_a_missions_map_error_reaches_the_mission_message_and_its_view(
    stack: Stack, received: list[Mission]
) -> None:
    body = {"uav_id": "uav-5", "scenario": "env2", "finetune_episodes": 0}
    plain = arrived(received, post_mission(stack, body)["mission_id"])
    assert (plain.map_error_db, plain.map_error_seed) == (0.0, 0)  # no error by default
    erred = {**body, "map_error_db": 6.0, "map_error_corr_m": 80.0, "map_error_seed": 3}
    mission = arrived(received, post_mission(stack, erred)["mission_id"])
    assert (mission.map_error_db, mission.map_error_corr_m, mission.map_error_seed) == (6, 80, 3)
    view = stack.http.get(f"/v1/missions/{mission.mission_id}").json()
    assert (view["map_error_db"], view["map_error_corr_m"], view["map_error_seed"]) == (6, 80, 3)
    view = stack.http.get(f"/v1/missions/{plain.mission_id}").json()
    assert (view["map_error_db"], view["map_error_corr_m"]) == (0.0, 50.0)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("map_error_db", -1.0),
        ("map_error_db", "NaN"),
        ("map_error_db", "x"),
        ("map_error_corr_m", 0.0),
        ("map_error_corr_m", -10.0),
        ("map_error_corr_m", "Infinity"),
        ("map_error_seed", -1),
    ],
)
def test_a_bad_map_error_is_422_with_a_reason(stack: Stack, field: str, value: Any) -> None:
    body = {"uav_id": "uav-1", "scenario": "env2", field: value}
    answer = stack.http.post("/v1/missions", json=body)
    assert answer.status_code == 422, answer.text
    (error,) = answer.json()["detail"]
    assert error["loc"] == ["body", field] and error["msg"]


@pytest.mark.parametrize(
    ("path", "body", "loc"),
    [
        ("/v1/missions", {"uav_id": "uav-1", "scenario": "env2", "finetune_episode": 9}, []),
        (
            "/v1/missions",
            {"uav_id": "uav-1", "scenario": "env2", "users": [{"x_m": 1, "y_m": 2, "z_m": 3}]},
            ["users", 0],
        ),
        ("/v1/trainings", {"scenario": "env2", "max_episode": 5}, []),
        ("/v1/demand", {"scenario": "env2", "users": [{"x_m": 1, "y_m": 2}], "within_m": 9}, []),
    ],
)
def test_an_unknown_key_is_422_naming_it(
    stack: Stack, path: str, body: dict[str, Any], loc: list[Any]
) -> None:
    # a misspelt option would otherwise take its default (a mission of 400 episodes)
    answer = stack.http.post(path, json=body)
    assert answer.status_code == 422, answer.text
    (error,) = answer.json()["detail"]
    unknown = {"finetune_episode", "z_m", "max_episode", "within_m"}
    assert error["type"] == "extra_forbidden" and error["loc"][:-1] == ["body", *loc]
    assert error["loc"][-1] in unknown


def test_an_unknown_query_parameter_is_422_naming_it(stack: Stack) -> None:
    answer = stack.http.get("/v1/models", params={"limit": -1})  # /v1/models takes no limit
    assert answer.status_code == 422, answer.text
    (error,) = answer.json()["detail"]
    assert error["loc"] == ["query", "limit"] and "takes: scenario" in error["msg"]
    assert stack.http.get("/v1/models", params={"scenario": "env2"}).status_code == 200


def status(mission_id: str, uav_id: str, phase: int, **fields: Any) -> MissionStatus:
    return MissionStatus(mission_id=mission_id, uav_id=uav_id, phase=phase, **fields)


def telemetry(mission_id: str, uav_id: str, step: int) -> Telemetry:
    return Telemetry(
        uav_id=uav_id,
        mission_id=mission_id,
        step=step,
        x_m=100.0 + 10 * step,
        y_m=200.0,
        model_id="env2-ft",
        time_unix_ms=int(time.time() * 1e3),
    )


def test_the_status_follows_what_the_uav_publishes(stack: Stack) -> None:
    uav = "uav-3"
    mission_id = post_mission(stack, {"uav_id": uav, "scenario": "env2"})["mission_id"]
    path = f"/v1/missions/{mission_id}"
    session = stack.zenoh

    put(
        session,
        keys.uav_mission_status(uav),
        status(
            mission_id, uav, MissionStatus.PHASE_FINETUNING, episodes_done=5, episodes_budget=200
        ),
    )
    view = poll(stack.http, path, lambda v: v["status"] == "finetuning", timeout_s=10)
    assert view["finetune"] == {"episodes_done": 5, "episodes_budget": 200}

    # malformed samples and samples of another UAV are dropped; the rApp goes on
    session.put(keys.uav_telemetry(uav), b"\xff\x00garbage", encoding=encoding_of(Telemetry))
    session.put(keys.uav_telemetry(uav), telemetry(mission_id, uav, 9).SerializeToString())
    put(session, keys.uav_telemetry("uav-4"), telemetry(mission_id, "uav-4", 9))

    for step in (1, 0):  # out of order on purpose
        put(session, keys.uav_telemetry(uav), telemetry(mission_id, uav, step))
    view = poll(stack.http, path, lambda v: len(v["trajectory_xy_m"]) == 2, timeout_s=10)
    assert view["status"] == "flying" and view["model_id"] == "env2-ft"
    assert view["trajectory_xy_m"] == [[100.0, 200.0], [110.0, 200.0]]

    flown = [Point2(x_m=100.0 + 10 * i, y_m=200.0) for i in range(4)]
    result = MissionResult(
        mission_id=mission_id,
        uav_id=uav,
        scenario="env2",
        model_id="env2-ft",
        reached=True,
        steps=3,
        cost=4.5,
        optimal_cost=4.0,
        trajectory=flown,
        xapp_actions=2,
        local_fallback_actions=1,
    )
    put(session, keys.uav_mission_result(uav), result)
    view = poll(stack.http, path, lambda v: v["status"] == "completed", timeout_s=10)
    assert view["trajectory_xy_m"] == [[p.x_m, p.y_m] for p in flown]
    assert view["result"]["reached"] and view["result"]["optimal_cost"] == 4.0
    assert (view["result"]["xapp_actions"], view["result"]["local_fallback_actions"]) == (2, 1)

    # a late sample does not take a completed mission back
    put(session, keys.uav_mission_status(uav), status(mission_id, uav, MissionStatus.PHASE_FLYING))
    put(session, keys.uav_telemetry(uav), telemetry(mission_id, uav, 2))
    assert wait_until(lambda: len(stack.http.get(path).json()["trajectory_xy_m"]) == 4)
    assert stack.http.get(path).json()["status"] == "completed"


def test_a_failure_reported_by_the_uav_fails_the_mission(stack: Stack) -> None:
    uav = "uav-5"
    mission_id = post_mission(stack, {"uav_id": uav, "scenario": "env2"})["mission_id"]
    failed = status(mission_id, uav, MissionStatus.PHASE_FAILED, detail="no model")
    put(stack.zenoh, keys.uav_mission_status(uav), failed)
    view = poll(stack.http, f"/v1/missions/{mission_id}", lambda v: v["status"] == "failed", 10)
    assert view["detail"] == "no model"


def test_a_mission_no_uav_accepts_fails_after_the_deadline_with_the_reason(stack: Stack) -> None:
    from services.non_rt_ric.bus.missions import ACCEPT_DEADLINE_S

    board = stack.rapp.missions
    absent = post_mission(stack, {"uav_id": "uav-absent", "scenario": "env2"})
    assert absent["uav_up"] is False and f"within {ACCEPT_DEADLINE_S:.0f} s" in absent["note"]
    waiting = absent["mission_id"]
    token = stack.zenoh.liveliness().declare_token(keys.uav_alive("uav-6"))
    try:
        up = post_mission(stack, {"uav_id": "uav-6", "scenario": "env2"})
    finally:
        token.undeclare()
    assert up["uav_up"] is True and up["note"] is None
    taken = up["mission_id"]
    put(
        stack.zenoh,
        keys.uav_mission_status("uav-6"),
        status(taken, "uav-6", MissionStatus.PHASE_ACCEPTED),
    )
    poll(stack.http, f"/v1/missions/{taken}", lambda v: v["status"] == "accepted", 10)
    assert waiting not in board.expire_unaccepted()  # (not yet)
    expired = board.expire_unaccepted(now=time.monotonic() + ACCEPT_DEADLINE_S + 1)
    assert waiting in expired and taken not in expired
    view = stack.http.get(f"/v1/missions/{waiting}").json()
    assert view["status"] == "failed" and view["detail"].startswith("not accepted: uav-absent")
    assert stack.http.get(f"/v1/missions/{taken}").json()["status"] == "accepted"


def test_delete_cancels_a_mission_that_has_not_ended(stack: Stack) -> None:
    cancels = collect(stack.zenoh, keys.uav_mission_cancel("uav-4"), MissionCancel)
    waiting = post_mission(stack, {"uav_id": "uav-4", "scenario": "env2"})["mission_id"]
    answer = stack.http.delete(f"/v1/missions/{waiting}", params={"reason": "wrong city"})
    assert answer.status_code == 202, answer.text
    assert answer.json()["status"] == "failed"  # no UAV had it: ended here at once
    assert answer.json()["detail"] == "cancelled: wrong city"
    assert stack.http.delete(f"/v1/missions/{waiting}").status_code == 409  # ended already
    assert stack.http.delete("/v1/missions/x-nothing").status_code == 404
    flying = post_mission(stack, {"uav_id": "uav-4", "scenario": "env2"})["mission_id"]
    put(
        stack.zenoh,
        keys.uav_mission_status("uav-4"),
        status(flying, "uav-4", MissionStatus.PHASE_FLYING),
    )
    poll(stack.http, f"/v1/missions/{flying}", lambda v: v["status"] == "flying", 10)
    answer = stack.http.delete(f"/v1/missions/{flying}")
    assert answer.status_code == 202 and answer.json()["status"] == "flying"  # the UAV ends it
    assert answer.json()["detail"].startswith("cancel requested")
    assert wait_until(lambda: {c.mission_id for c in cancels} == {waiting, flying})
    wrong = {"Authorization": "Bearer x"}
    assert stack.http.delete(f"/v1/missions/{flying}", headers=wrong).status_code == 401


def test_a_flight_that_does_not_reach_its_target_ends_not_reached(
    stack: Stack, caplog: pytest.LogCaptureFixture
) -> None:
    uav = "uav-9"
    before = stack.http.get("/health").json()["missions"]
    mission_id = post_mission(stack, {"uav_id": uav, "scenario": "env2"})["mission_id"]
    path = f"/v1/missions/{mission_id}"
    flying = status(
        mission_id, uav, MissionStatus.PHASE_FLYING, detail="flying the fine-tune x (promoted)"
    )
    put(stack.zenoh, keys.uav_mission_status(uav), flying)
    put(stack.zenoh, keys.uav_telemetry(uav), telemetry(mission_id, uav, 0))
    poll(stack.http, path, lambda v: v["status"] == "flying", timeout_s=10)
    result = MissionResult(
        mission_id=mission_id,
        uav_id=uav,
        scenario="env2",
        model_id=BASE_ID,
        finetuned_model_id="env2-ft-withheld",
        finetune_promoted=False,
        gate_detail="withheld, the parent flies: its success is below the parent's",
        reached=False,
        steps=300,
        cost=304.8,
        optimal_cost=127.1,
        trajectory=[Point2(x_m=100.0, y_m=200.0)] * 301,
    )
    with caplog.at_level("WARNING", logger="services.non_rt_ric.bus.missions"):
        put(stack.zenoh, keys.uav_mission_result(uav), result)
        view = poll(stack.http, path, lambda v: v["status"] == "not_reached", timeout_s=10)
    assert not view["result"]["reached"] and view["result"]["steps"] == 300
    assert view["result"]["model_id"] == BASE_ID and not view["result"]["finetune_promoted"]
    assert view["result"]["finetuned_model_id"] == "env2-ft-withheld"
    # the detail is the outcome's, not the flight's
    assert (
        view["detail"]
        == f"not reached: 300 steps flown, cost 304.8 (optimum 127.1), model {BASE_ID}"
    )
    warnings = [r for r in caplog.records if r.levelname == "WARNING" and mission_id in r.message]
    assert warnings and "NOT REACHED" in warnings[0].message, caplog.text

    # counted on /health; a late status does not make it completed
    after = stack.http.get("/health").json()["missions"]
    assert after["not_reached"] == before["not_reached"] + 1
    assert after["completed"] == before["completed"]
    put(
        stack.zenoh,
        keys.uav_mission_status(uav),
        status(mission_id, uav, MissionStatus.PHASE_COMPLETED),
    )
    put(
        stack.zenoh,
        keys.uav_mission_status(uav),
        status(mission_id, uav, MissionStatus.PHASE_FLYING),
    )
    time.sleep(0.3)
    assert stack.http.get(path).json()["status"] == "not_reached"


def test_a_not_reached_status_from_the_uav_is_final(stack: Stack) -> None:
    uav = "uav-10"
    mission_id = post_mission(stack, {"uav_id": uav, "scenario": "env2"})["mission_id"]
    ended = status(
        mission_id, uav, MissionStatus.PHASE_NOT_REACHED, detail="not reached: 300 steps"
    )
    put(stack.zenoh, keys.uav_mission_status(uav), ended)
    view = poll(
        stack.http, f"/v1/missions/{mission_id}", lambda v: v["status"] == "not_reached", 10
    )
    assert view["detail"] == "not reached: 300 steps"


def test_missions_are_listed_newest_first(stack: Stack) -> None:
    first = post_mission(stack, {"uav_id": "uav-6", "scenario": "env2"})["mission_id"]
    second = post_mission(stack, {"uav_id": "uav-6", "scenario": "env2"})["mission_id"]
    listed = [m["mission_id"] for m in stack.http.get("/v1/missions").json()["missions"]]
    assert listed[:2] == [second, first]
