"""A Zenoh router on loopback for the wire tests (one per module)."""

from collections.abc import Iterator

import pytest

from tests.support.loopback import zenoh_router


@pytest.fixture(scope="module")
def router_endpoint() -> Iterator[str]:
    """Endpoint of a router-mode session listening on a free loopback port."""
    with zenoh_router() as (_session, endpoint):
        yield endpoint
