"""Fixtures of the tests that drive every service at once (bad input: OpenAPI fuzzing, the
garbage sweep, path traversal)."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from tests.support.everything import Everything, running_everything


@pytest.fixture(scope="module")
def everything(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Everything]:
    """Every service running for the tests of a module, with a seeded store and one UAV
    agent (``sweep-uav``, an id no fuzzed request is likely to send a mission to)."""
    with running_everything(tmp_path_factory.mktemp("everything"), uav_id="sweep-uav") as e:
        yield e
