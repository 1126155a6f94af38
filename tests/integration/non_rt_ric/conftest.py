"""Fixtures of the rApp tests: the whole stack the rApp needs, for real and in-process
(:func:`tests.support.rapp.running_stack`)."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from tests.support.rapp import Stack, running_stack


@pytest.fixture(scope="module")
def stack(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Stack]:
    """One stack for the tests of a module, with an empty registry and bootstrap off."""
    with running_stack(tmp_path_factory.mktemp("rapp")) as running:
        yield running
