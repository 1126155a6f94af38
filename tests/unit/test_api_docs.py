"""Every service's ``/docs`` page and its assets come from the service itself (no CDN)."""

from __future__ import annotations

import re

import pytest
from fastapi.testclient import TestClient

from services.api_docs import ASSETS_PATH, api_app


@pytest.fixture
def client() -> TestClient:
    app = api_app(title="probe")

    @app.get("/v1/thing")
    def thing() -> dict[str, int]:
        return {"n": 1}

    return TestClient(app)


@pytest.mark.parametrize(
    ("page", "script"), [("/docs", "swagger-ui-bundle.js"), ("/redoc", "redoc.standalone.js")]
)
def test_docs_pages_load_only_local_assets(client: TestClient, page: str, script: str) -> None:
    answer = client.get(page)
    assert answer.status_code == 200
    urls = re.findall(r"""(?:src|href|url)\s*[:=]\s*['"]([^'"]+)['"]""", answer.text)
    assert urls, answer.text
    assert all(not u.startswith(("http:", "https:", "//")) for u in urls), urls
    assert f"{ASSETS_PATH}/{script}" in urls


def test_docs_assets_are_served(client: TestClient) -> None:
    js = client.get(f"{ASSETS_PATH}/swagger-ui-bundle.js")
    assert js.status_code == 200 and len(js.content) > 100_000
    assert client.get(f"{ASSETS_PATH}/swagger-ui.css").status_code == 200
    assert client.get("/openapi.json").json()["paths"].keys() == {"/v1/thing"}
    assert client.get(f"{ASSETS_PATH}/redoc.standalone.js").status_code == 200
