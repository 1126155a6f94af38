"""Schemathesis against the OpenAPI of the SDL, the xApp and the rApp, each served for real
(uvicorn) in front of a real Zenoh router and a seeded SQLite store: every generated request,
valid or not (schemathesis' positive and negative cases, boundary values), must get an answer
below 500. The rApp's token is sent, so its guarded routes are fuzzed past the 401.

Left out: ``GET /v1/telemetry/stream`` (an endless event stream; its own tests are in
``non_rt_ric/test_rapp_dashboard.py``). ``POST /v1/trainings`` is fuzzed in full: the rApp
runs no training worker here, so every job it accepts stays queued and costs no CPU.

Run with ``-s`` to see how many cases each API got and the status codes they drew.

Deterministic by default (Hypothesis derandomized: the same cases on every run, so a random
find never fails an unrelated change). ``UAVORAN_FUZZ_RANDOM=1`` draws new cases and
``UAVORAN_FUZZ_EXAMPLES`` sets how many: ``benchmarks/bench_fuzz.py`` runs that longer search;
what it finds becomes a regression case in the tests (e.g. an id starting with ``@``, a
verbatim chunk in Zenoh's key grammar, in ``tests/unit/wire/test_wire_keys.py``).
"""

from __future__ import annotations

import os
from collections import Counter
from collections.abc import Iterator
from typing import Any

import httpx
import pytest
import schemathesis
from fastapi import FastAPI
from hypothesis import HealthCheck, settings
from schemathesis.checks import not_a_server_error

from services.near_rt_ric.main import create_app as xapp_app
from services.non_rt_ric.main import create_app as rapp_app
from services.shared_data_layer.main import create_app as sdl_app
from tests.support.databases import BACKENDS
from tests.support.everything import Everything, running_sdl

EXAMPLES = int(os.environ.get("UAVORAN_FUZZ_EXAMPLES", "30"))
"""Most generated examples per operation and phase (schemathesis adds its boundary cases)."""
RANDOM = os.environ.get("UAVORAN_FUZZ_RANDOM") == "1"
"""Draw new cases on each run (the benchmark) instead of the fixed, derandomized ones."""

CASES: Counter[tuple[str, int]] = Counter()
"""(API, status code) of every case sent."""

fuzzed = settings(
    max_examples=EXAMPLES,
    deadline=None,
    database=None,
    derandomize=not RANDOM,
    suppress_health_check=list(HealthCheck),
)


@pytest.fixture(scope="module", autouse=True)
def report() -> Iterator[None]:
    """Print the cases each API got, by status code, once the module is done."""
    yield
    for api in sorted({api for api, _ in CASES}):
        codes = {code: n for (a, code), n in sorted(CASES.items()) if a == api}
        print(f"\n{api}: {sum(codes.values())} cases, by status: {codes}")


def offline_schema(app: FastAPI) -> schemathesis.BaseSchema:
    """The OpenAPI of ``app``, as its service serves it (``test_the_served_schemas_are_
    the_fuzzed_ones``). Built at import: schemathesis parametrizes at collection, before the
    services run (its fixture-based lazy loader does not work with pytest 9.2)."""
    return schemathesis.openapi.from_dict(app.openapi())


_ABSENT: Any = None
"""Stands for the services' parts: building the apps to read their schemas touches none."""

SCHEMAS = {
    "sdl": offline_schema(sdl_app(_ABSENT)),
    "xapp": offline_schema(xapp_app(_ABSENT, _ABSENT)),
    "rapp": offline_schema(rapp_app(_ABSENT, _ABSENT, _ABSENT, _ABSENT, "")),
}


def base_urls(everything: Everything) -> dict[str, str]:
    """Base URL of each API."""
    return {"sdl": everything.sdl_url, "xapp": everything.xapp_url, "rapp": everything.rapp_url}


def test_the_served_schemas_are_the_fuzzed_ones(everything: Everything) -> None:
    for api, url in base_urls(everything).items():
        served = httpx.get(f"{url}/openapi.json").raise_for_status().json()
        assert served == SCHEMAS[api].raw_schema, api


def call(case: schemathesis.Case, base_url: str, api: str, **headers: str) -> None:
    """Send ``case`` to ``api`` at ``base_url``; fail on a 5xx answer; count it."""
    response = case.call_and_validate(
        base_url=base_url,
        headers=headers,
        checks=[not_a_server_error],
        timeout=60,
    )
    CASES[api, response.status_code] += 1


@pytest.fixture(scope="module", params=BACKENDS)
def sdl_url(
    request: pytest.FixtureRequest, everything: Everything, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[str]:
    """The SDL's REST API on each database: the one of ``everything`` (SQLite), and one on
    PostgreSQL of its own (which refuses what SQLite lets by, a NUL character)."""
    if request.param == "sqlite":
        yield everything.sdl_url
        return
    with running_sdl(tmp_path_factory.mktemp("sdl-pg"), backend=request.param) as sdl:
        yield sdl.url


@SCHEMAS["sdl"].parametrize()
@fuzzed
def test_the_sdl_never_answers_5xx(case: schemathesis.Case, sdl_url: str) -> None:
    call(case, sdl_url, "sdl")


@SCHEMAS["xapp"].parametrize()
@fuzzed
def test_the_xapp_never_answers_5xx(case: schemathesis.Case, everything: Everything) -> None:
    call(case, everything.xapp_url, "xapp")


@SCHEMAS["rapp"].exclude(path="/v1/telemetry/stream").parametrize()
@fuzzed
def test_the_rapp_never_answers_5xx(case: schemathesis.Case, everything: Everything) -> None:
    call(case, everything.rapp_url, "rapp", Authorization=f"Bearer {everything.token}")
