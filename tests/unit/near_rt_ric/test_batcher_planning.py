"""The batcher serving a planning model: requests carry the UAV's state, not a vector, and the
action is the one the UAV's own copy of the model picks from the same state; what no UAV can
be in is refused before it is queued."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest

from services.near_rt_ric.inference.batcher import Batcher
from services.near_rt_ric.inference.errors import InvalidRequest
from services.near_rt_ric.inference.maps import MapState
from tests.support.models import observations, saved_model
from uavoran.env.core import TrajectoryCore
from uavoran.env.map_observation import MapObserver, MapRasters
from uavoran.env.presets import training_env_config
from uavoran.model.generalist import load_model_ref
from uavoran.model.planning import PlanningPolicy
from uavoran.model.policy import GreedyPolicy


@pytest.fixture(scope="module")
def flights() -> tuple[TrajectoryCore, MapRasters]:
    """Eight UAVs a few steps into munich's episodes, and the xApp's rasters of its map."""
    env = training_env_config("munich", observation="map")
    core = TrajectoryCore(env, 8)
    core.reset(np.random.default_rng(3), np.arange(8))
    for _ in range(3):
        core.step(np.random.default_rng(4).integers(4, size=8))
    return core, MapRasters(core.radio_maps, env.step_m)


@pytest.fixture
def batcher() -> Iterator[Batcher]:
    service = Batcher(256)
    service.start()
    try:
        yield service
    finally:
        service.stop()


def _state(core: TrajectoryCore, i: int, **changes) -> MapState:
    state = MapState(
        (float(core.pos[i, 0]), float(core.pos[i, 1])),
        (float(core.target[i, 0]), float(core.target[i, 1])),
        int(core.last_move[i]),
        core.config.reach_tolerance_m,
    )
    return MapState(**{**{f: getattr(state, f) for f in state.__slots__}, **changes})


def test_the_xapp_answers_what_the_uavs_own_copy_would(flights, batcher) -> None:
    core, rasters = flights
    model = load_model_ref("generalist")
    served, local = PlanningPolicy.of(model), PlanningPolicy.of(model)
    futures = [batcher.submit(served, _state(core, i), rasters=rasters) for i in range(8)]
    decisions = [f.result(timeout=60) for f in futures]
    q_local = local.q_values(MapObserver(core).observe())
    assert [d.action for d in decisions] == q_local.argmax(axis=1).tolist()
    np.testing.assert_allclose([d.q_values for d in decisions], q_local, rtol=1e-6)
    assert {d.model_id for d in decisions} == {model.model_id}


def test_a_request_of_the_other_kind_or_off_the_map_is_refused(flights, batcher) -> None:
    core, rasters = flights
    planning = PlanningPolicy.of(load_model_ref("generalist"))
    flat = GreedyPolicy(saved_model(1))
    with pytest.raises(InvalidRequest, match="planning model"):
        batcher.submit(planning, observations(1)[0], rasters=rasters).result(timeout=10)
    with pytest.raises(InvalidRequest, match="not the UAV's state"):
        batcher.submit(flat, _state(core, 0)).result(timeout=10)
    far = _state(core, 0, position_xy_m=(5000.0, 100.0))
    with pytest.raises(InvalidRequest, match="outside the scenario's map"):
        batcher.submit(planning, far, rasters=rasters).result(timeout=10)
    lost = _state(core, 0, target_xy_m=(100.0, -1.0))
    with pytest.raises(InvalidRequest, match="target"):
        batcher.submit(planning, lost, rasters=rasters).result(timeout=10)


def test_a_wire_state_no_uav_can_be_in_is_refused() -> None:
    from uavoran.wire.messages import UavState

    ok = UavState(last_move=-1, reach_tolerance_m=30.0)
    assert MapState.of(ok).last_move == -1
    for bad, reason in (
        (UavState(last_move=4), "last move 4"),
        (UavState(reach_tolerance_m=-1.0), "negative"),
        (UavState(reach_tolerance_m=float("nan")), "NaN"),
    ):
        with pytest.raises(InvalidRequest, match=reason):
            MapState.of(bad)
