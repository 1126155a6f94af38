"""Names from outside never lead out of their directory. ``uavoran.paths.child`` is the one
place a name becomes a file name (a scenario's cached or shipped radio map); REST paths and
bodies and Zenoh keys and payloads carrying ``../``, absolute paths, NUL bytes or
URL-encoded traversal are refused with a clear error before any file is touched, and no
file appears outside the services' data and cache directories."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from tests.support import factories
from tests.support.everything import Everything
from tests.support.loopback import collect, wait_until
from uavoran.env.scenarios import cache_dir
from uavoran.errors import UserError
from uavoran.paths import child
from uavoran.radio.raytrace import SHIPPED_DIR, load_shipped
from uavoran.radio.wire import radiomap_to_proto
from uavoran.wire import codec, keys
from uavoran.wire.messages import Error, Mission, MissionStatus

TRAVERSALS = [
    "..",
    "../../etc/passwd",
    "/etc/passwd",
    "a\x00b",
    "..\\..\\windows",
    "%2e%2e%2f%2e%2e%2fetc%2fpasswd",
]
"""Names that try to leave a directory (the last one URL-encoded once more)."""

NOT_IDS = ["..", "../../etc/passwd", "/etc/passwd", "a\x00b"]
"""Those of :data:`TRAVERSALS` that no id may be (``/``, NUL, ``..``). The others are valid
ids (a backslash or a ``%`` is harmless in a key or a row): stored as names, never paths."""

URL_TRAVERSALS = [
    "..",
    "%2e%2e",
    "..%2F..%2Fetc%2Fpasswd",
    "%2Fetc%2Fpasswd",
    "a%00b",
    "%252e%252e",
]
"""The same in a URL path (percent-encoded as a client sends them)."""


@pytest.mark.parametrize("name", [*TRAVERSALS, ".hidden", "", "x" * 129])
def test_child_refuses_names_that_are_not_plain(name: str, tmp_path: Path) -> None:
    with pytest.raises(UserError, match="invalid name"):
        child(tmp_path, name, ".npz")


def test_child_refuses_a_link_leading_out_and_accepts_a_plain_name(tmp_path: Path) -> None:
    inside, outside = tmp_path / "inside", tmp_path / "outside"
    inside.mkdir()
    outside.mkdir()
    (inside / "base-1.npz").symlink_to(outside / "secret.npz")
    with pytest.raises(UserError, match="leads outside"):
        child(inside, "base-1", ".npz")
    assert child(inside, "base", ".npz") == inside / "base.npz"


def test_a_shipped_map_is_read_only_from_the_package(tmp_path: Path) -> None:
    for name in TRAVERSALS:
        with pytest.raises(UserError, match="invalid name"):
            load_shipped(name)
    assert load_shipped("munich").name == "munich"
    assert SHIPPED_DIR.is_dir()


def outside_files(everything: Everything) -> set[Path]:
    """Files beside the services' data directory: the test session's temporary root, less
    the data directory and the folders of single tests."""
    data_dir = everything.settings.data_dir.resolve()
    beside = (
        path
        for path in data_dir.parent.rglob("*")
        if not path.is_relative_to(data_dir)
        and not path.relative_to(data_dir.parent).parts[0].startswith("test_")
    )
    return set(beside)


@pytest.fixture(scope="module")
def before(everything: Everything) -> set[Path]:
    """:func:`outside_files` before the module's requests."""
    return outside_files(everything)


@pytest.fixture(scope="module")
def http(everything: Everything) -> Iterator[dict[str, httpx.Client]]:
    """An HTTP client per API (the rApp's with its token)."""
    token = {"Authorization": f"Bearer {everything.token}"}
    clients = {
        "sdl": httpx.Client(base_url=everything.sdl_url, timeout=30),
        "xapp": httpx.Client(base_url=everything.xapp_url, timeout=30),
        "rapp": httpx.Client(base_url=everything.rapp_url, headers=token, timeout=30),
    }
    yield clients
    for client in clients.values():
        client.close()


REST_PATHS = {
    "rapp": [
        "/v1/scenarios/{}",
        "/v1/scenarios/{}/radiomap.png",
        "/v1/scenarios/{}/outage.png",
        "/v1/models/{}",
        "/v1/models/{}/weights",
        "/v1/trainings/{}",
        "/v1/missions/{}",
    ],
    "sdl": [
        "/v1/models/{}",
        "/v1/models/{}/weights",
        "/v1/trainings/{}",
        "/v1/missions/{}",
        "/v1/missions/{}/telemetry",
    ],
}


def test_rest_paths_with_traversal_are_refused(
    http: dict[str, httpx.Client], before: set[Path]
) -> None:
    for api, paths in REST_PATHS.items():
        for path in paths:
            for name in URL_TRAVERSALS:
                response = http[api].get(path.format(name))
                assert response.status_code in (404, 422), (api, path, name, response.text)
                assert response.headers["content-type"].startswith("application/json")
                assert "detail" in response.json()


def test_rest_bodies_with_traversal_are_refused(http: dict[str, httpx.Client]) -> None:
    for name in TRAVERSALS:
        bodies = {
            ("rapp", "/v1/demand"): {"scenario": name, "users": [{"x_m": 1, "y_m": 1}]},
            ("rapp", "/v1/trainings"): {"scenario": "base", "chain": [name]},
            ("rapp", "/v1/missions"): {"uav_id": "uav-9", "scenario": name},
            ("xapp", "/v1/action"): {"uav_id": "u", "scenario": name, "observation": [0.0]},
        }
        for (api, path), body in bodies.items():
            response = http[api].post(path, json=body)
            # 422: not a scenario (or not an id); 404: an id, but no model of that scenario
            assert response.status_code in (404, 422), (path, name, response.text)
            assert response.json()["detail"], (path, name)


def test_zenoh_names_with_traversal_are_refused(everything: Everything) -> None:
    session = everything.zenoh
    for name in ("..", "."):  # the only traversal a key chunk could carry
        replies = list(session.get(f"oran/v1/sdl/radiomaps/{name}", timeout=10))
        error = codec.decode(Error, replies[0].err.payload, replies[0].err.encoding)
        assert error.code == Error.CODE_INVALID_ARGUMENT and "not . or .." in error.message
    for name in NOT_IDS:
        message = radiomap_to_proto(factories.radio_map())
        message.name = name
        data, encoding = codec.encode(message)
        replies = list(
            session.get(keys.sdl_upload(keys.UploadKind.RADIOMAPS), payload=data, encoding=encoding)
        )
        error = codec.decode(Error, replies[0].err.payload, replies[0].err.encoding)
        assert error.code == Error.CODE_INVALID_ARGUMENT, (name, error)
        assert "invalid radio map name" in error.message or "NUL" in error.message


def test_a_mission_naming_a_traversal_scenario_fails_with_the_reason(
    everything: Everything,
) -> None:
    uav = everything.uav
    assert uav is not None
    statuses = collect(everything.zenoh, keys.uav_mission_status(uav.uav_id), MissionStatus)
    for n, name in enumerate(TRAVERSALS):
        mission = Mission(mission_id=f"escape-{n}", uav_id=uav.uav_id, scenario=name)
        codec.put(everything.zenoh, keys.uav_mission(uav.uav_id), mission)

        def failed(mission_id: str = mission.mission_id) -> list[MissionStatus]:
            return [
                s
                for s in statuses
                if s.mission_id == mission_id and s.phase == MissionStatus.PHASE_FAILED
            ]

        assert wait_until(lambda f=failed: bool(f())), name
        assert "unknown scenario" in failed()[0].detail


def test_the_dashboards_static_files_stay_in_their_folder(http: dict[str, httpx.Client]) -> None:
    for name in URL_TRAVERSALS[1:]:  # (the client itself resolves a bare ..)
        response = http["rapp"].get(f"/static/{name}")
        assert response.status_code == 404, (name, response.text[:80])
    assert http["rapp"].get("/static/../../../../etc/passwd").status_code == 404


def test_nothing_was_written_outside_the_data_and_cache_directories(
    everything: Everything, before: set[Path]
) -> None:
    """Last in the module: every refusal above has been made by now."""
    assert outside_files(everything) == before
    cached = [p for p in cache_dir().rglob("*") if p.is_file() or p.is_symlink()]
    assert all(p.suffix == ".npz" and not p.is_symlink() for p in cached), cached
