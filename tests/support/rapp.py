"""The rApp in the tests: the stack it needs, for real and in-process (a Zenoh router on
loopback, the SDL on SQLite, the rApp with its REST API on a free port and tiny training
budgets, an HTTP client and a Zenoh client), and its jobs polled."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import httpx
import torch
import zenoh

from services.launcher import SystemSettings
from services.non_rt_ric.app import NonRtRic
from services.non_rt_ric.core.config import TrainingDefaults
from services.runtime import api_token
from services.shared_data_layer.app import SharedDataLayer
from tests.support.databases import reachable
from tests.support.loopback import client_settings, wait_until, zenoh_router
from uavoran.agent.config import TrainConfig, model_spec
from uavoran.model.checkpoint import SavedModel
from uavoran.model.wire import model_artifact
from uavoran.wire.messages import ModelArtifact
from uavoran.wire.session import open_session

TINY = TrainingDefaults(max_episodes=4, num_envs=2, eval_episodes=5)
"""Budgets of the tests' training jobs (plumbing, not learning)."""


JOB_TIMEOUT_S = 300.0
"""Generous bound for a tiny training job to finish on a busy 2-core machine [s]."""


@dataclass
class Stack:
    """A running router + SDL + rApp, an HTTP client of the rApp, a Zenoh client."""

    sdl: SharedDataLayer
    rapp: NonRtRic
    http: httpx.Client
    zenoh: zenoh.Session


def stack_settings(endpoint: str, tmp_path: Path, **overrides: Any) -> SystemSettings:
    """The settings of the SDL and the rApp of a stack on the router at ``endpoint``: the SDL's
    SQLite file and the data directory in ``tmp_path``; ``overrides``: more settings."""
    return client_settings(
        endpoint,
        SystemSettings,
        database_url=f"sqlite:///{tmp_path / 'sdl.sqlite3'}",
        data_dir=tmp_path,
        **overrides,
    )


@contextmanager
def running_stack(
    tmp_path: Path,
    *,
    before_rapp: Callable[[zenoh.Session], None] | None = None,
    **overrides: Any,
) -> Iterator[Stack]:
    """Start the stack on its own router (bootstrap off unless ``overrides`` say otherwise);
    ``before_rapp`` runs on the client session once the SDL answers, before the rApp starts."""
    with zenoh_router() as (_router, endpoint):
        settings = stack_settings(
            endpoint, tmp_path, **{"rapp_port": 0, "rapp_bootstrap": False, **overrides}
        )
        with (
            SharedDataLayer(settings, rest=False) as sdl,
            open_session(client_settings(endpoint)) as client,
        ):
            assert wait_until(lambda: reachable(client)), "the SDL never answered"
            if before_rapp is not None:
                before_rapp(client)
            with (
                NonRtRic(settings, training_defaults=TINY) as rapp,
                httpx.Client(
                    base_url=f"http://127.0.0.1:{rapp.rest_port}",
                    headers={"Authorization": f"Bearer {api_token(settings)}"},
                    timeout=60,
                ) as http,
            ):
                yield Stack(sdl, rapp, http, client)


def poll(
    http: httpx.Client,
    path: str,
    until: Callable[[Any], bool],
    timeout_s: float = JOB_TIMEOUT_S,
) -> Any:
    """GET ``path`` until ``until(json)`` holds; its last answer (AssertionError if never)."""
    answers: list[Any] = []

    def done() -> bool:
        answers.append(http.get(path).raise_for_status().json())
        return until(answers[-1])

    assert wait_until(done, timeout_s=timeout_s), f"{path}: never as expected: {answers[-1:]}"
    return answers[-1]


def finished(job: dict[str, Any]) -> bool:
    """Whether a training job is done, either way."""
    return job["status"] in ("completed", "failed", "interrupted")


def stub_model(
    model_id: str, scenario: str = "base", obs_dim: int = 250, parent: str | None = None
) -> ModelArtifact:
    """A uav-oran model artifact with tiny weights (registry and mission tests need a model
    in the SDL, not a trained one)."""
    model = SavedModel(
        state_dict={"w": torch.zeros(2, 2)},
        model_id=model_id,
        scenario=scenario,
        parent=parent,
        spec=model_spec(TrainConfig().override(hidden=(8,)), obs_dim, 4),
        config={"note": "stub"},
        metrics={"success_rate": 0.5},
    )
    return model_artifact(model)
