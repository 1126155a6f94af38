"""The rApp's REST API over real HTTP, on an empty registry: health, OpenAPI, scenarios and
their pictures, demand identification (the library's answer), and a 422 with a reason for
every invalid body."""

from __future__ import annotations

import json
import math
from pathlib import Path

import httpx
import numpy as np
import pytest

from services.non_rt_ric.core.scenarios import USERS_PER_AREA
from services.runtime import API_TOKEN_FILE, api_token
from tests.support.rapp import Stack, running_stack
from uavoran.demand import identify_target
from uavoran.env.config import EnvConfig
from uavoran.env.core import EpisodeSampler
from uavoran.env.scenarios import SCENARIOS, get_scenario
from uavoran.link import DemandConfig


def test_health_is_ok_when_zenoh_and_the_sdl_answer(stack: Stack) -> None:
    answer = stack.http.get("/health")
    assert answer.status_code == 200
    assert answer.json() == {
        "status": "ok",
        "zenoh": "open",
        "sdl": "reachable",
        "trainings": {"queued": 0, "running": 0, "completed": 0, "failed": 0, "interrupted": 0},
        "missions": {
            phase: 0
            for phase in (
                "published",
                "accepted",
                "downloading",
                "finetuning",
                "uploading",
                "flying",
                "completed",
                "failed",
                "not_reached",
            )
        },
    }


def test_openapi_documents_every_resource(stack: Stack) -> None:
    assert stack.http.get("/docs").status_code == 200
    paths = stack.http.get("/openapi.json").json()["paths"]
    for path in (
        "/health",
        "/v1/scenarios",
        "/v1/scenarios/{name}",
        "/v1/scenarios/{name}/radiomap.png",
        "/v1/demand",
        "/v1/trainings",
        "/v1/trainings/{job_id}",
        "/v1/models",
        "/v1/models/{model_id}",
        "/v1/missions",
        "/v1/missions/{mission_id}",
    ):
        assert path in paths


def test_scenarios_list_and_describe_the_library_scenarios(stack: Stack) -> None:
    listed = stack.http.get("/v1/scenarios").json()["scenarios"]
    assert [s["name"] for s in listed] == list(SCENARIOS)
    base = stack.http.get("/v1/scenarios/base").json()
    assert base == next(s for s in listed if s["name"] == "base")
    scenario = get_scenario("base")
    radio_map = scenario.radio_map()
    assert base["altitude_m"] == radio_map.altitude_m
    assert base["size_m"] == list(radio_map.size_m)
    assert base["max_steps"] == scenario.max_steps
    assert base["launch_area"] == scenario.launch_area.to_dict()
    assert base["target_area"] == scenario.target_area.to_dict()
    assert len(base["sites_m"]) == 7 and all(len(site) == 3 for site in base["sites_m"])


def test_an_unknown_scenario_is_404_naming_the_known_ones(stack: Stack) -> None:
    for path in ("/v1/scenarios/atlantis", "/v1/scenarios/atlantis/radiomap.png"):
        answer = stack.http.get(path)
        assert answer.status_code == 404
        assert "atlantis" in answer.json()["detail"] and "env1" in answer.json()["detail"]


def test_radiomap_png_is_a_png_and_is_kept(stack: Stack) -> None:
    first = stack.http.get("/v1/scenarios/env2/radiomap.png")
    assert first.status_code == 200 and first.headers["content-type"] == "image/png"
    assert first.content[:8] == b"\x89PNG\r\n\x1a\n"
    assert stack.http.get("/v1/scenarios/env2/radiomap.png").content == first.content


@pytest.mark.parametrize("within", ["map", "target-area"])
def test_demand_answers_what_identify_target_answers(stack: Stack, within: str) -> None:
    scenario = get_scenario("base")
    radio_map = scenario.radio_map()
    users = scenario.target_area.sample(np.random.default_rng(3), (USERS_PER_AREA,))
    users[:5] -= 600.0  # some users away from the target area
    body = {
        "scenario": "base",
        "users": [{"x_m": x, "y_m": y} for x, y in users],
        "sinr_threshold_db": 12.0,
        "within": within,
    }
    answer = stack.http.post("/v1/demand", json=body)
    assert answer.status_code == 200, answer.text
    if within == "target-area":
        candidates = EpisodeSampler(scenario, radio_map, EnvConfig()).candidates_m
    else:
        xs, ys = radio_map.cell_centers_m()
        gx, gy = np.meshgrid(xs, ys)
        candidates = np.stack([gx[~radio_map.nofly], gy[~radio_map.nofly]], axis=1)
    local = identify_target(
        users, candidates, radio_map.altitude_m, DemandConfig(sinr_threshold_db=12.0)
    ).to_dict()
    assert answer.json()["target"] == local["target"]
    assert answer.json()["served_users"] == local["served_users"]
    assert answer.json()["served_fraction"] == pytest.approx(local["served_fraction"])


USER = {"x_m": 1500.0, "y_m": 1500.0}
INVALID = [
    ("/v1/demand", {"scenario": "atlantis", "users": [USER]}, "known scenarios"),
    ("/v1/demand", {"scenario": "base", "users": []}, "at least 1"),
    ("/v1/demand", {"scenario": "base"}, "users"),
    ("/v1/demand", {"scenario": "base", "users": [{"x_m": 5000.0, "y_m": 10.0}]}, "outside"),
    ("/v1/demand", {"scenario": "base", "users": [{"x_m": math.inf, "y_m": 1.0}]}, "finite"),
    ("/v1/demand", {"scenario": "base", "users": [USER], "within": "sky"}, "within"),
    ("/v1/demand", {"scenario": "base", "users": [USER], "sinr_threshold_db": 99}, "60"),
    ("/v1/trainings", {"scenario": "atlantis"}, "known scenarios"),
    ("/v1/trainings", {"scenario": "base", "chain": ["env1", "nowhere"]}, "known scenarios"),
    ("/v1/trainings", {"scenario": "base", "max_episodes": 0}, "greater than or equal"),
    ("/v1/trainings", {"scenario": "base", "num_envs": 1000}, "less than or equal"),
    ("/v1/trainings", {"scenario": "base", "seed": -1}, "greater than or equal"),
    ("/v1/trainings", {"scenario": "base", "base_model_id": "a/b"}, "invalid id"),
    ("/v1/missions", {"scenario": "base", "users": [USER]}, "uav_id"),
    ("/v1/missions", {"uav_id": "u 1", "scenario": "base"}, "invalid id"),
    ("/v1/missions", {"uav_id": "u1", "scenario": "atlantis"}, "known scenarios"),
    ("/v1/missions", {"uav_id": "u1", "scenario": "base", "users": []}, "at least 1"),
    (
        "/v1/missions",
        {"uav_id": "u1", "scenario": "base", "users": [{"x_m": -100.0, "y_m": 0.0}]},
        "outside",
    ),
    (
        "/v1/missions",
        {
            "uav_id": "u1",
            "scenario": "base",
            "users": [USER],
            "target_area": {"x_min_m": 0, "x_max_m": 10, "y_min_m": 0, "y_max_m": 10},
        },
        "not both",
    ),
    (
        "/v1/missions",
        {
            "uav_id": "u1",
            "scenario": "base",
            "target_area": {"x_min_m": 10, "x_max_m": 0, "y_min_m": 0, "y_max_m": 10},
        },
        "x_min_m < x_max_m",
    ),
    (
        "/v1/missions",
        {
            "uav_id": "u1",
            "scenario": "env2",
            "target_area": {"x_min_m": 0, "x_max_m": 9000, "y_min_m": 0, "y_max_m": 10},
        },
        "outside",
    ),
    (
        "/v1/missions",
        {"uav_id": "u1", "scenario": "base", "finetune_episodes": 10**6},
        "less than or equal",
    ),
]


@pytest.mark.parametrize(("path", "body", "reason"), INVALID)
def test_an_invalid_body_is_422_with_a_reason(
    stack: Stack, path: str, body: dict, reason: str
) -> None:
    content = json.dumps(body)  # (httpx's json= would refuse Infinity before sending it)
    answer = stack.http.post(path, content=content, headers={"content-type": "application/json"})
    assert answer.status_code == 422, answer.text
    assert reason in answer.text


def test_a_body_that_is_not_json_is_422(stack: Stack) -> None:
    answer = stack.http.post(
        "/v1/demand", content=b"{not json", headers={"content-type": "application/json"}
    )
    assert answer.status_code == 422


def test_unknown_ids_are_404(stack: Stack) -> None:
    for path in ("/v1/trainings/train-0", "/v1/missions/mission-0", "/v1/models/m-0"):
        answer = stack.http.get(path)
        assert answer.status_code == 404, path
        assert answer.json()["detail"]


def test_an_empty_registry_lists_no_model_and_refuses_missions_and_transfers(
    stack: Stack,
) -> None:
    assert stack.http.get("/v1/models").json()["models"] == []
    assert stack.http.get("/v1/models", params={"scenario": "base"}).json()["models"] == []
    assert stack.http.get("/v1/models", params={"scenario": "atlantis"}).status_code == 422
    mission = stack.http.post("/v1/missions", json={"uav_id": "u1", "scenario": "base"})
    assert mission.status_code == 409 and "no root model" in mission.json()["detail"]
    transfer = stack.http.post("/v1/trainings", json={"scenario": "env1", "base_model_id": "m-0"})
    assert transfer.status_code == 422 and "not stored" in transfer.json()["detail"]
    assert stack.http.get("/v1/trainings").json() == {"trainings": []}


def test_without_the_sdl_health_is_503_and_registry_reads_say_why(tmp_path: Path) -> None:
    with running_stack(tmp_path) as stack:
        stack.sdl.stop()
        health = stack.http.get("/health")
        assert health.status_code == 503
        assert health.json()["status"] == "unavailable" and health.json()["sdl"] == "unreachable"
        for answer in (
            stack.http.get("/v1/models"),
            stack.http.get("/v1/models/m-0"),
            stack.http.post("/v1/missions", json={"uav_id": "u1", "scenario": "env2"}),
        ):
            assert answer.status_code == 503, answer.text
            assert "did not answer" in answer.json()["detail"]
        assert stack.http.post("/v1/demand", json={"scenario": "env2", "users": [USER]}).is_success


@pytest.mark.parametrize("path", ["/v1/missions", "/v1/trainings"])
@pytest.mark.parametrize("authorization", [None, "Bearer wrong-token", "Basic dXNlcjpwdw=="])
def test_mutating_endpoints_need_the_bearer_token(
    stack: Stack, path: str, authorization: str | None
) -> None:
    headers = {"Authorization": authorization} if authorization else {}
    body = {"uav_id": "uav-1", "scenario": "base"} if "missions" in path else {"scenario": "base"}
    answer = httpx.post(f"{stack.http.base_url}{path}", json=body, headers=headers, timeout=30)
    assert answer.status_code == 401, answer.text
    assert answer.headers["www-authenticate"] == "Bearer"
    assert "bearer token" in answer.json()["detail"]
    # reads stay open
    assert httpx.get(f"{stack.http.base_url}{path}", timeout=30).status_code == 200


def test_the_token_is_generated_once_and_kept_owner_only(stack: Stack) -> None:
    path = stack.rapp.settings.data_dir / API_TOKEN_FILE
    assert path.stat().st_mode & 0o777 == 0o600
    assert api_token(stack.rapp.settings) == path.read_text().strip()
    assert len(path.read_text().strip()) >= 32


def test_an_id_zenoh_reserves_is_refused_before_any_query(stack: Stack) -> None:
    # a chunk starting with @ is verbatim in Zenoh's key grammar: no queryable would match it,
    # so the query could only time out; it is a 422 with the reason instead
    for path in ("/v1/models/@x/weights", "/v1/models/@x", "/v1/models/@x/scratch-reference"):
        answer = stack.http.get(path)
        assert answer.status_code == 422, (path, answer.text)
        assert "not start with @" in answer.text
