"""Transfer learning and the paper's continual-transfer chain (Algorithm 1)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from uavoran.agent.config import TrainConfig, apply_spec, training_env_config
from uavoran.agent.trainer import TrainResult, train, write_outputs
from uavoran.model.checkpoint import SavedModel


def scenario_config(config: TrainConfig, scenario: str) -> TrainConfig:
    """``config`` in another scenario (same reward, observation and hyper-parameters)."""
    return replace(config, env=replace(config.env, scenario=scenario))


def run_chain(
    scenarios: list[str],
    config: TrainConfig,
    out_dir: str | Path,
    start: SavedModel | None = None,
    progress: bool = True,
) -> list[TrainResult]:
    """Algorithm 1: train the first scenario from scratch (or start from ``start``), then
    warm-start each next scenario from the previous model. Writes each stage's outputs to
    ``out_dir/<index>-<scenario>/`` and records ``eta_time`` and ``eta_energy`` (time and
    energy relative to the first stage) in each summary."""
    results: list[TrainResult] = []
    parent = start
    for i, scenario in enumerate(scenarios):
        cfg = scenario_config(config, scenario)
        result = train(cfg, parent, progress=progress)
        first = results[0].metrics if results else result.metrics
        result.metrics = replace(
            result.metrics,
            eta_time=result.metrics.train_time_s / first.train_time_s,
            eta_energy=result.metrics.energy_wh / max(first.energy_wh, 1e-12),
        )
        write_outputs(result, Path(out_dir) / f"{i}-{scenario}")
        results.append(result)
        parent = result.model
    return results


def default_config(scenario: str = "base", **overrides) -> TrainConfig:
    """The default training config in ``scenario``, with field overrides."""
    return TrainConfig(env=training_env_config(scenario)).override(**overrides)


def transfer_config(parent: SavedModel, scenario: str, **overrides) -> TrainConfig:
    """The config of a transfer from ``parent`` into ``scenario``: the parent's network and
    observation (from its spec, :func:`uavoran.agent.config.apply_spec`), reward and
    hyper-parameters, the defaults' run settings (:class:`~uavoran.agent.config.RunConfig`),
    then ``overrides``. The parent's map error is not inherited: the error between the map
    given and the true one belongs to the world flown, so the transfer takes the scenario's
    own (:class:`~uavoran.env.config.EnvConfig`'s ``map_error_*`` left None) unless the caller
    sets it. A generalist parent becomes the frozen base of the default learner
    (with a position grid, the memory of its own city), which learns the residual. How much
    it explores follows the parent's zero-shot score there (measured at episode 0, see
    :func:`uavoran.agent.trainer.train`)."""
    # the network and what it reads from the parent's spec, its training settings from the
    # record of its run
    inherited = apply_spec(TrainConfig.from_dict(parent.config), parent.flat_spec)
    defaults = TrainConfig()
    env = replace(
        inherited.env,
        scenario=scenario,
        map_error_db=None,
        map_error_corr_m=None,
        map_error_seed=None,
    )
    network = inherited.network
    if env.observation == "egocentric":
        # a generalist is the frozen base of the default learner, which sees the position the
        # patch observation adds in front of the egocentric one and learns the city's residual
        env = replace(env, observation="patch")
        network = replace(
            network,
            grid_levels=defaults.network.grid_levels,
            mirror_frame=False,
            generalist_base=True,
        )
    config = replace(inherited, env=env, run=defaults.run, network=network)
    return config.override(**overrides)
