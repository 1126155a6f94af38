"""``POST /v1/scenarios`` over the real stack (Zenoh router, SDL on SQLite, rApp): a city
registered with its map is stored in the SDL, listed, described and drawn; bad input is one
422 line naming the field (a library's name or a taken one: 409) and stores nothing; a
training and a mission may name it, and a UAV agent flies the mission to completion."""

from __future__ import annotations

import base64
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from services.shared_data_layer.storage import reads
from services.uav_oru.app import UavAgent
from services.uav_oru.settings import UavSettings
from tests.support import factories
from tests.support.loopback import client_settings, wait_until
from tests.support.models import FINETUNE, untrained_base
from tests.support.rapp import Stack, finished, poll, running_stack
from uavoran.env.scenarios import Area, get_scenario, unregister
from uavoran.model.wire import model_artifact
from uavoran.wire import keys
from uavoran.wire.messages import ModelArtifact
from uavoran.wire.query import request, upload

PNG = b"\x89PNG\r\n\x1a\n"


def body(name: str, /, **changes: Any) -> dict[str, Any]:
    """A registration of the test city (:func:`factories.city_table`) as JSON, ``changes``
    applied (None removes a key)."""
    table = factories.city_table(name)
    table["radio_map"] = base64.b64encode(table["radio_map"]).decode()
    table.update(changes)
    return {k: v for k, v in table.items() if v is not None}


def stored(stack: Stack, name: str) -> bool:
    """Whether the SDL holds anything of scenario ``name``: the scenario, or a map."""
    with stack.sdl.sessions() as session:
        return (
            reads.scenario(session, name) is not None or reads.radio_map(session, name) is not None
        )


@pytest.fixture(scope="module")
def stack(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Stack]:
    """The stack; scenarios it registered are forgotten by this process afterwards."""
    with running_stack(tmp_path_factory.mktemp("scenarios")) as running:
        yield running
    for name in ("ottawa", "taken", "hull", "gatineau"):
        unregister(name)


def test_a_registered_scenario_is_stored_listed_described_and_drawn(stack: Stack) -> None:
    answer = stack.http.post("/v1/scenarios", json=body("ottawa"))
    assert answer.status_code == 201, answer.text
    assert answer.headers["location"] == "/v1/scenarios/ottawa"
    info = answer.json()
    assert (info["name"], info["source"], info["max_steps"]) == ("ottawa", "registered", 200)
    assert info["size_m"] == [600.0, 400.0] and info["extent_m"] == [0.0, 600.0, 0.0, 400.0]
    assert info["launch_area"] == factories.CITY_LAUNCH
    assert info["sites_m"] == [[100.0, 300.0, 25.0]]
    assert stored(stack, "ottawa")

    again = stack.http.post("/v1/scenarios", json=body("ottawa"))
    assert again.status_code == 200 and again.json() == info  # idempotent

    listed = stack.http.get("/v1/scenarios").json()["scenarios"]
    assert listed[-1] == info and {"base", "munich"} <= {s["name"] for s in listed}

    unregister("ottawa")  # this process forgets it: the rApp finds it in the SDL again
    assert stack.http.get("/v1/scenarios/ottawa").json() == info
    for picture in ("radiomap.png", "outage.png"):
        png = stack.http.get(f"/v1/scenarios/ottawa/{picture}")
        assert png.status_code == 200 and png.content.startswith(PNG), picture


TOWER = factories.CITY_TOWER
BAD = {
    "radio_map missing": ({"radio_map": None}, "radio_map"),
    "radio_map not base64": ({"radio_map": "not base64!"}, "radio_map"),
    "radio_map not a map": ({"radio_map": base64.b64encode(b"PK no zip").decode()}, "radio_map"),
    "launch_area outside": (
        {"launch_area": {"x_min_m": -50.0, "x_max_m": 100.0, "y_min_m": 20.0, "y_max_m": 120.0}},
        "launch_area",
    ),
    "target_area outside": (
        {"target_area": {**factories.CITY_TARGET, "y_max_m": 450.0}},
        "target_area",
    ),
    "launch_area all no-fly": (
        {"launch_area": {**TOWER, "x_min_m": 305.0, "x_max_m": 395.0, "y_min_m": 105.0}},
        "launch_area",
    ),
    "launch_area missing": ({"launch_area": None}, "launch_area"),
    "max_steps 0": ({"max_steps": 0}, "max_steps"),
    "max_steps negative": ({"max_steps": -5}, "max_steps"),
    "max_steps missing": ({"max_steps": None}, "max_steps"),
    "max_steps a float": ({"max_steps": 2.5}, "max_steps"),
    "name a path": ({"name": "../../etc/passwd"}, "name"),
    "name a scenario file": ({"name": "hull.toml"}, "name"),
    "name missing": ({"name": None}, "name"),
    "an unknown key": ({"p2m": {"noise_dbm": -90}}, "p2m"),
}


@pytest.mark.parametrize("case", BAD)
def test_bad_input_is_one_422_line_naming_the_field_and_stores_nothing(
    stack: Stack, case: str
) -> None:
    changes, field = BAD[case]
    answer = stack.http.post("/v1/scenarios", json=body("hull", **changes))
    assert answer.status_code == 422, answer.text
    detail = answer.json()["detail"]
    assert isinstance(detail, str) and "\n" not in detail and field in detail, detail
    assert not stored(stack, "hull")
    assert stack.http.get("/v1/scenarios/hull").status_code == 404


def test_a_library_name_or_a_taken_one_is_409_and_stores_nothing(stack: Stack) -> None:
    for name in ("munich", "gen-7", "generated"):
        answer = stack.http.post("/v1/scenarios", json=body(name))
        assert answer.status_code == 409 and "library" in answer.json()["detail"], answer.text
    assert stack.http.get("/v1/scenarios/munich").json()["source"] == "raytraced"

    assert stack.http.post("/v1/scenarios", json=body("taken")).status_code == 201
    other = stack.http.post("/v1/scenarios", json=body("taken", max_steps=333))
    assert other.status_code == 409 and "already stored" in other.json()["detail"], other.text
    assert stack.http.get("/v1/scenarios/taken").json()["max_steps"] == 200


def test_registering_needs_the_bearer_token(stack: Stack) -> None:
    answer = stack.http.post("/v1/scenarios", json=body("gatineau"), headers={"Authorization": ""})
    assert answer.status_code == 401 and not stored(stack, "gatineau")


def test_a_training_can_name_a_registered_scenario(stack: Stack) -> None:
    assert stack.http.post("/v1/scenarios", json=body("gatineau")).status_code == 201
    unregister("gatineau")  # the worker process gets it from the rApp, which asks the SDL
    job = stack.http.post("/v1/trainings", json={"scenario": "gatineau"})
    assert job.status_code == 202, job.text
    done = poll(stack.http, f"/v1/trainings/{job.json()['id']}", finished)
    assert done["status"] == "completed", done
    model = request(stack.zenoh, keys.sdl_model(done["model_id"], weights=False), ModelArtifact)
    assert model.scenario == "gatineau"


def test_without_the_sdl_the_library_is_still_listed_and_registering_is_503(
    tmp_path: Path,
) -> None:
    with running_stack(tmp_path) as stack:
        stack.sdl.stop()
        listed = stack.http.get("/v1/scenarios")
        assert listed.status_code == 200 and listed.json()["scenarios"][0]["name"] == "base"
        answer = stack.http.post("/v1/scenarios", json=body("nowhere-yet"))
        assert answer.status_code == 503 and "did not answer" in answer.json()["detail"]


@pytest.fixture
def city(tmp_path: Path) -> Iterator[Stack]:
    """A stack of its own for a mission: a ``base`` model in the SDL before the rApp."""
    base = untrained_base()
    with running_stack(
        tmp_path, before_rapp=lambda c: upload(c, keys.UploadKind.MODELS, model_artifact(base))
    ) as running:
        yield running
    unregister("kanata")


def test_a_mission_to_a_registered_scenario_is_flown_to_completion(city: Stack) -> None:
    assert city.http.post("/v1/scenarios", json=body("kanata")).status_code == 201
    endpoint = city.rapp.settings.zenoh_connect[0]
    settings = client_settings(endpoint, UavSettings, uav_id="uav-k", uav_action_deadline_ms=20)
    with UavAgent(settings, finetune_overrides=FINETUNE):
        assert wait_until(lambda: city.http.get("/v1/uavs").json()["uavs"] == ["uav-k"])
        mission = {"uav_id": "uav-k", "scenario": "kanata", "finetune_episodes": 24}
        accepted = city.http.post("/v1/missions", json=mission)
        assert accepted.status_code == 202, accepted.text
        path = f"/v1/missions/{accepted.json()['mission_id']}"
        view = poll(
            city.http, path, lambda v: v["status"] in ("completed", "not_reached", "failed")
        )
    assert view["status"] in ("completed", "not_reached"), view["detail"]
    result = view["result"]
    assert view["status"] == ("completed" if result["reached"] else "not_reached")
    assert result["steps"] > 0 and result["optimal_cost"] is not None
    target = Area(**factories.CITY_TARGET)
    assert target.contains(np.array([view["target"]["x_m"], view["target"]["y_m"]]))
    flown = np.array(view["trajectory_xy_m"])
    assert get_scenario("kanata").radio_map().contains(flown).all()
    finetuned = result["finetuned_model_id"]  # stored, withheld or not, under its parent
    model = request(city.zenoh, keys.sdl_model(finetuned, weights=False), ModelArtifact)
    assert model.scenario == "kanata" and model.parent_model_id
