"""The container setup (Dockerfile, docker-compose.yml, deploy/zenoh/router.json5) checked
against what the code reads, without a Docker engine: every UAVORAN_* variable is one the
code reads and parses, commands are the CLI's, ports the settings' defaults, every service
has a healthcheck and waits for the healthy ones it needs, the UAV agent scales, the router
configuration is one Zenoh itself accepts and requires a user/password every service has."""

from __future__ import annotations

import json
import os
import re
import socket
import tomllib
from functools import cache
from importlib.metadata import version
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import pytest
import yaml
import zenoh

from services import zenoh_access
from services.cli import build_system_parser
from services.healthcheck import CHECKS
from services.launcher import SystemSettings
from services.near_rt_ric.settings import XappSettings
from services.non_rt_ric.settings import RappSettings
from services.shared_data_layer.settings import SdlSettings
from services.uav_oru.settings import HOSTNAME, UavSettings
from tests.support.loopback import free_endpoint
from uavoran.wire.errors import WireError
from uavoran.wire.session import open_session
from uavoran.wire.settings import ENV_PREFIX as PREFIX
from uavoran.wire.settings import ZenohSettings

ROOT = Path(__file__).resolve().parents[2]
SETTINGS: dict[str, type[ZenohSettings]] = {
    "sdl": SdlSettings,
    "rapp": RappSettings,
    "xapp": XappSettings,
    "uav": UavSettings,
}
"""The settings class each part of ``uavoran serve PART`` reads."""
REST_PORT = {"sdl": "sdl_port", "rapp": "rapp_port", "xapp": "xapp_port"}
"""The settings field of each part's REST port."""
READ_BY_EVERY_PART = {"UAVORAN_LOG_LEVEL", "UAVORAN_CACHE_DIR"}
"""Variables read with ``os.environ.get`` by every service process."""
ROUTER_CONFIG = ROOT / "deploy/zenoh/router.json5"
DEFAULT = re.compile(r"\$\{(\w+)(?::-([^}]*))?\}")
"""``${NAME}`` or ``${NAME:-default}`` in compose: what compose substitutes from its shell."""


@cache
def compose() -> dict[str, Any]:
    """docker-compose.yml, parsed (YAML merge keys resolved)."""
    return yaml.safe_load((ROOT / "docker-compose.yml").read_text())


def services() -> dict[str, dict[str, Any]]:
    """The compose services by name."""
    return compose()["services"]


def project_services() -> dict[str, dict[str, Any]]:
    """The services that run a part of this project (``uavoran serve PART``), by name: those of
    its image outside an optional profile."""
    return {name: s for name, s in services().items() if "build" in s and "profiles" not in s}


def ray_services() -> dict[str, dict[str, Any]]:
    """The services of the optional ``ray`` profile, by name."""
    return {name: s for name, s in services().items() if "ray" in s.get("profiles", ())}


def ray_command(argv: list[str]) -> tuple[str, dict[str, Any]]:
    """A ``ray SUBCOMMAND ...`` command line parsed by Ray's own CLI (nothing run): the
    subcommand and its options."""
    from ray.scripts.scripts import cli

    name, *args = argv
    assert name in cli.commands, f"ray has no command {name}"
    return name, cli.commands[name].make_context(name, list(args)).params


def part_of(service: dict[str, Any]) -> str:
    """The PART of a project service's ``serve PART`` command (parsed by the CLI)."""
    return build_system_parser().parse_args(service["command"]).part


@cache
def dockerfile() -> list[tuple[str, str]]:
    """The Dockerfile's instructions ``(KEYWORD, arguments)``, continuation lines joined."""
    text = re.sub(r"\\\n", " ", (ROOT / "Dockerfile").read_text())
    lines = [line.strip() for line in text.splitlines()]
    return [
        (word.upper(), rest.strip())
        for word, _, rest in (line.partition(" ") for line in lines if line and line[0] != "#")
    ]


def instructions(keyword: str) -> list[str]:
    """The arguments of every ``keyword`` instruction, in order."""
    return [rest for word, rest in dockerfile() if word == keyword]


def variables_read_by_the_code() -> set[str]:
    """UAVORAN_* variables: the settings fields of every part (:class:`SystemSettings`), and
    those read with ``os.environ.get``."""
    names = {f"{PREFIX}{field}".upper() for field in SystemSettings.model_fields}
    pattern = re.compile(r"environ\.get\(\s*\"(UAVORAN_[A-Z0-9_]+)\"")
    for package in ("uavoran", "services"):
        for path in (ROOT / package).rglob("*.py"):
            names |= set(pattern.findall(path.read_text()))
    return names


def interpolated(value: object) -> str:
    """``value`` as compose makes it when the shell sets none of its variables."""
    return DEFAULT.sub(lambda m: m.group(2) or "", str(value))


def environment(service: dict[str, Any]) -> dict[str, str]:
    """A service's environment as strings, ``${NAME:-default}`` resolved to its default."""
    return {name: interpolated(value) for name, value in service.get("environment", {}).items()}


def router_config(key: str) -> Any:
    """A value of deploy/zenoh/router.json5, read by Zenoh (which refuses unknown keys)."""
    return json.loads(zenoh.Config.from_file(str(ROUTER_CONFIG)).get_json(key))


def settings_of(service: dict[str, Any], monkeypatch: pytest.MonkeyPatch) -> Any:
    """The settings a project service builds from its environment (and nothing else of this
    one): those of its part's class."""
    for name in list(os.environ):
        if name.startswith(PREFIX):
            monkeypatch.delenv(name)
    for name, value in environment(service).items():
        monkeypatch.setenv(name, value)
    return SETTINGS[part_of(service)]()


def test_every_uavoran_variable_is_read_by_the_code() -> None:
    known = variables_read_by_the_code()
    assert {"UAVORAN_ZENOH_CONNECT", "UAVORAN_LOG_LEVEL", "UAVORAN_CACHE_DIR"} <= known
    for name, service in services().items():
        unknown = {v for v in environment(service) if v.startswith(PREFIX)} - known
        assert not unknown, f"{name}: {sorted(unknown)} are read by no code"
    dockerfile_env = " ".join(instructions("ENV"))
    assert set(re.findall(r"UAVORAN_[A-Z0-9_]+", dockerfile_env)) <= known


@pytest.mark.parametrize("name", sorted(project_services()))
def test_every_uavoran_variable_of_a_service_is_one_its_part_reads(name: str) -> None:
    service = project_services()[name]
    fields = SETTINGS[part_of(service)].model_fields
    reads = {f"{PREFIX}{field}".upper() for field in fields} | READ_BY_EVERY_PART
    unread = {v for v in environment(service) if v.startswith(PREFIX)} - reads
    assert not unread, f"{name}: its part ({part_of(service)}) does not read {sorted(unread)}"


@pytest.mark.parametrize("name", sorted(project_services()))
def test_project_services_are_zenoh_clients_of_the_router(
    name: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    settings = settings_of(services()[name], monkeypatch)
    assert settings.zenoh_mode == "client"
    [endpoint] = settings.zenoh_connect
    protocol, address = endpoint.split("/", 1)
    host, port = address.rsplit(":", 1)
    assert protocol == "tcp" and host == "zenoh" and host in services()
    assert [e.rsplit(":", 1)[1] for e in router_config("listen/endpoints")] == [port]


def test_commands_are_parts_of_uavoran_serve() -> None:
    scripts = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]
    [entrypoint] = instructions("ENTRYPOINT")
    assert json.loads(entrypoint) == ["uavoran"] and "uavoran" in scripts
    parts = {name: part_of(s) for name, s in project_services().items()}
    assert parts == {
        "shared-data-layer": "sdl",
        "near-rt-ric": "xapp",
        "non-rt-ric": "rapp",
        "uav-oru": "uav",
    }
    [default] = instructions("CMD")
    assert build_system_parser().parse_args(json.loads(default)).part in CHECKS


@pytest.mark.parametrize("name", ["shared-data-layer", "near-rt-ric", "non-rt-ric"])
def test_rest_apis_are_published_on_the_settings_default_ports(
    name: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    service = services()[name]
    part = part_of(service)
    settings = settings_of(service, monkeypatch)
    port = getattr(settings, REST_PORT[part])
    assert port == SETTINGS[part].model_fields[REST_PORT[part]].default
    assert service["ports"] == [f"{port}:{port}"]
    assert getattr(settings, f"{part}_host") == "0.0.0.0"  # reachable from outside


def test_every_service_has_a_healthcheck_and_waits_for_healthy_dependencies() -> None:
    for name, service in services().items():
        test = service.get("healthcheck", {}).get("test")
        assert test and test[0] in ("CMD", "CMD-SHELL"), f"{name}: no healthcheck"
        for target, condition in service.get("depends_on", {}).items():
            assert target in services(), f"{name} depends on unknown {target}"
            assert condition == {"condition": "service_healthy"}, f"{name} -> {target}"
            assert "healthcheck" in services()[target], f"{name} waits for {target}"
    for name, service in project_services().items():
        test = service["healthcheck"]["test"]
        assert test == ["CMD", "python", "-m", "services.healthcheck", part_of(service)], name
    [healthcheck] = instructions("HEALTHCHECK")  # the part of process 1, whichever it is
    assert json.loads(healthcheck.split(" CMD ", 1)[1]) == ["python", "-m", "services.healthcheck"]


def test_services_start_after_what_they_need() -> None:
    needs = {name: set(s.get("depends_on", {})) for name, s in services().items()}
    assert needs["shared-data-layer"] >= {"zenoh", "postgres"}
    assert needs["near-rt-ric"] >= {"zenoh", "shared-data-layer"}
    assert needs["non-rt-ric"] >= {"zenoh", "shared-data-layer"}
    assert needs["uav-oru"] >= {"zenoh", "shared-data-layer", "near-rt-ric"}


def test_zenoh_router_configuration() -> None:
    router = services()["zenoh"]
    name, tag = router["image"].split(":")
    assert name == "eclipse/zenoh"
    assert tag.split(".")[:2] == version("eclipse-zenoh").split(".")[:2], "router != client"
    source, target, *_ = router["volumes"][0].split(":")
    assert ROOT / source == ROUTER_CONFIG
    assert router["command"] == ["-c", target]
    assert router_config("mode") == "router"
    assert router_config("scouting/multicast/enabled") is False
    url = urlsplit(router["healthcheck"]["test"][-1])
    assert url.port == router_config("plugins/rest/http_port")
    assert router["ports"] == ["7447:7447"]


def dictionary_file() -> Path:
    """The router's user/password dictionary on this machine: the file of the compose secret
    that router.json5's ``dictionary_file`` names (compose mounts it at /run/secrets/NAME)."""
    path = router_config("transport/auth/usrpwd/dictionary_file")
    secret = path.removeprefix("/run/secrets/")
    assert path == f"/run/secrets/{secret}" and secret in services()["zenoh"]["secrets"]
    return ROOT / interpolated(compose()["secrets"][secret]["file"])


def test_the_router_requires_a_user_password_every_service_has(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    accepted = set(dictionary_file().read_text().splitlines())
    for name, service in project_services().items():
        settings = settings_of(service, monkeypatch)
        assert settings.zenoh_user and settings.zenoh_password, f"{name}: no Zenoh credentials"
        line = f"{settings.zenoh_user}:{settings.zenoh_password.get_secret_value()}"
        assert line in accepted, f"{name}: its default credentials are not in the dictionary"
        raw = service["environment"]["UAVORAN_ZENOH_PASSWORD"]
        assert DEFAULT.fullmatch(raw), f"{name}: the password must come from the shell / .env"


def test_the_routers_access_control_holds_each_service_to_its_role(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """router.json5's access control, as Zenoh reads it, is services.zenoh_access's rules for
    the users the services log in with (the UAV replicas share the role ``uav``) and the
    operator's ``uavoran``, which is in the dictionary too."""
    users = {
        name: settings_of(service, monkeypatch).zenoh_user
        for name, service in project_services().items()
    }
    assert users == {
        "shared-data-layer": "sdl",
        "near-rt-ric": "xapp",
        "non-rt-ric": "rapp",
        "uav-oru": zenoh_access.ANY_UAV,
    }
    roles = {zenoh_access.OPERATOR: "uavoran", **{user: user for user in users.values()}}
    read = router_config("access_control")
    for subject in read["subjects"]:  # (Zenoh fills in the subject fields it was not given)
        for field in [k for k, v in subject.items() if v is None]:
            del subject[field]
    expected = zenoh_access.access_control(roles)
    by_id = lambda config: {  # noqa: E731 (the order of the roles is no matter)
        (part, entry["id"]): entry
        for part in ("rules", "subjects", "policies")
        for entry in config[part]
    }
    assert by_id(read) == by_id(expected)
    assert (read["enabled"], read["default_permission"]) == (True, "deny")
    accepted = {line.split(":", 1)[0] for line in dictionary_file().read_text().splitlines()}
    assert accepted == set(roles.values())


def test_the_router_configuration_runs_and_refuses_clients_without_credentials(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """deploy/zenoh/router.json5 opened by this Zenoh (on a loopback port, with the dictionary
    of the compose secret): a service's settings get a session, no credentials do not."""
    endpoint = free_endpoint()
    router = ZenohSettings(
        zenoh_mode="router",
        zenoh_config_file=ROUTER_CONFIG,
        zenoh_listen=[endpoint],
        zenoh_auth_dictionary_file=dictionary_file(),
    )
    service = settings_of(services()["uav-oru"], monkeypatch)
    client = service.model_copy(update={"zenoh_connect": [endpoint]})
    with open_session(router):
        with open_session(client) as session:
            assert session.info.routers_zid()
        anonymous = client.model_copy(update={"zenoh_user": None, "zenoh_password": None})
        with pytest.raises(WireError, match="cannot open"):
            open_session(anonymous)


def test_postgres_is_the_sdl_database(monkeypatch: pytest.MonkeyPatch) -> None:
    postgres = services()["postgres"]
    env = environment(postgres)
    assert postgres["healthcheck"]["test"][:2] == ["CMD", "pg_isready"]
    assert f"{postgres['volumes'][0].split(':')[0]}" in compose()["volumes"]
    url = urlsplit(settings_of(services()["shared-data-layer"], monkeypatch).database_url)
    assert url.scheme == "postgresql+psycopg" and url.hostname == "postgres"
    assert (url.username, url.password, url.path) == (
        env["POSTGRES_USER"],
        env["POSTGRES_PASSWORD"],
        f"/{env['POSTGRES_DB']}",
    )


def test_uav_oru_scales_with_one_id_per_replica(monkeypatch: pytest.MonkeyPatch) -> None:
    uav = services()["uav-oru"]
    assert "container_name" not in uav and "ports" not in uav and "hostname" not in uav
    assert HOSTNAME in environment(uav)["UAVORAN_UAV_ID"]
    ids = set()
    for container_id in ("0f1e2d3c4b5a", "a5b4c3d2e1f0"):
        monkeypatch.setattr(socket, "gethostname", lambda c=container_id: c)
        ids.add(settings_of(uav, monkeypatch).uav_id)
    assert ids == {"uav-0f1e2d3c4b5a", "uav-a5b4c3d2e1f0"}


def test_dockerfile_builds_a_cpu_image_run_by_a_user() -> None:
    assert instructions("FROM") == ["python:3.11-slim"]
    runs = instructions("RUN")
    torch = next(i for i, r in enumerate(runs) if "torch==" in r)
    assert "torch==2.13.0" in runs[torch]
    assert "--index-url https://download.pytorch.org/whl/cpu" in runs[torch]
    package = next(i for i, r in enumerate(runs) if re.search(r"pip install (/tmp/uavoran|\.)", r))
    assert torch < package
    [user] = instructions("USER")
    assert user.split(":")[0] not in ("root", "0")
    assert any(r.startswith("useradd") and r.split()[-1] == user for r in runs)
    ignored = (ROOT / ".dockerignore").read_text().split()
    for copy in instructions("COPY"):
        for source in copy.split()[:-1]:
            assert f"!{source}" in ignored and (ROOT / source).exists(), source


def test_the_ray_profile_is_a_head_and_a_worker_of_this_image() -> None:
    ray = ray_services()
    assert set(ray) == {"ray-head", "ray-worker"}
    deps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    assert any(re.match(r"ray\b", d) for d in deps)  # the image installs the project: Ray too
    for name, service in ray.items():
        assert service["profiles"] == ["ray"], name
        assert service["build"] == "." and service["image"] == services()["non-rt-ric"]["image"]
        assert service["entrypoint"] == ["ray"], name
    _, head = ray_command(ray["ray-head"]["command"])
    assert head["head"] and head["block"] and head["include_dashboard"] is False
    port = head["port"]
    assert ray["ray-head"]["ports"] == [f"{port}:{port}"]
    _, worker = ray_command(ray["ray-worker"]["command"])
    assert not worker["head"] and worker["block"] and worker["address"] == f"ray-head:{port}"
    assert ray["ray-worker"]["depends_on"] == {"ray-head": {"condition": "service_healthy"}}
    for name, host in (("ray-head", "127.0.0.1"), ("ray-worker", "ray-head")):
        check, params = ray_command(ray[name]["healthcheck"]["test"][2:])
        assert ray[name]["healthcheck"]["test"][:2] == ["CMD", "ray"]
        assert check == "health-check" and params["address"] == f"{host}:{port}", name
    # nothing of the default system waits for the optional profile
    for name, service in services().items():
        if "profiles" not in service:
            assert not set(service.get("depends_on", {})) & set(ray), name


def test_the_ray_nodes_share_the_token_of_a_secret() -> None:
    path = compose()["secrets"]["ray_auth_token"]["file"]
    token = (ROOT / interpolated(path)).read_text().split()
    assert len(token) == 1 and DEFAULT.fullmatch(path), "one token, its file from the shell"
    for name, service in ray_services().items():
        assert service["secrets"] == ["ray_auth_token"], name
        env = environment(service)
        assert env["RAY_AUTH_TOKEN_PATH"] == "/run/secrets/ray_auth_token", name


def test_the_rapp_trains_on_the_ray_profile_only_when_told(monkeypatch: pytest.MonkeyPatch) -> None:
    rapp = services()["non-rt-ric"]
    assert DEFAULT.fullmatch(rapp["environment"]["UAVORAN_RAY_ADDRESS"]), "from the shell"
    assert settings_of(rapp, monkeypatch).ray_address is None  # by default: its own worker
    _, head = ray_command(ray_services()["ray-head"]["command"])
    monkeypatch.setenv("UAVORAN_RAY_ADDRESS", f"ray-head:{head['port']}")
    assert RappSettings().ray_address == f"ray-head:{head['port']}"
    assert "ray_auth_token" in rapp["secrets"]
    assert environment(rapp)["RAY_AUTH_TOKEN_PATH"] == "/run/secrets/ray_auth_token"


def test_readme_says_how_to_scale_out() -> None:
    readme = (ROOT / "README.md").read_text()
    section = readme.split("## Past one machine", 1)[1].split("\n## ", 1)[0]
    for needed in ("ray start --head", "ray start --address", "--address HEAD:6379"):
        assert needed in section, needed
    for needed in ("UAVORAN_RAY_ADDRESS", "UAVORAN_ZENOH_CONNECT", "postgresql+psycopg://"):
        assert needed in section, needed
    assert "--profile ray" in section
    assert set(ray_services()) <= set(re.findall(r"ray-\w+", section))


def test_readme_says_how_to_run_the_containers() -> None:
    readme = (ROOT / "README.md").read_text()
    section = readme.split("## Containers", 1)[1].split("\n## ", 1)[0]
    assert "docker compose up" in section and "--scale uav-oru=" in section
