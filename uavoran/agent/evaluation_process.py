"""Greedy evaluations in a child process, so training never waits for them.

A training run evaluates its greedy policy against the planner every ``eval_every_episodes``
(by default every 100 training episodes, on 200 evaluation episodes: about 0.75 s each time on
``base``). In the training process that was about a fifth of a run's wall time.
:class:`EvaluationProcess` runs the same :class:`~uavoran.agent.evaluation.EvaluationSet` in a
spawned child on another core: the trainer sends it a snapshot of the policy network's weights,
goes on training, and reads the scores when they arrive. The child builds the evaluation set
(the planner's optima) while the trainer starts, so that set-up leaves the critical path too.

The snapshot travels through a ``multiprocessing`` pipe between two processes of the same run;
it is never written to disk (models are stored only as safetensors). A registered scenario the
run flies (:func:`uavoran.env.scenarios.register`) is passed to the child and registered there.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import traceback
from collections.abc import Callable
from multiprocessing.connection import Connection
from typing import Any

import numpy as np
import torch

from uavoran.agent.config import TrainConfig
from uavoran.agent.evaluation import EvaluationResult, EvaluationSet
from uavoran.agent.threads import use_cpu_threads
from uavoran.env.scenarios import export_registered, import_registered
from uavoran.model.policy import inference_network
from uavoran.model.spec import ModelSpec, spec_from_dict


def can_spawn_evaluator() -> bool:
    """Whether this process may start an evaluation process: a daemonic process (a
    ``multiprocessing`` pool worker, the rApp's training worker) may not have children."""
    return not multiprocessing.current_process().daemon


class EvaluationProcess:
    """A child process that scores policy snapshots on a run's fixed evaluation set.

    One snapshot is scored at a time, in the order sent; :meth:`ready` says, without waiting,
    whether the next score is in.

    Args:
        config: the run's config (its env, ``eval_episodes``, ``eval_seed``, network).
    """

    def __init__(self, config: TrainConfig):
        ctx = multiprocessing.get_context("spawn")
        self._conn, child = ctx.Pipe()
        self._process = ctx.Process(
            target=_serve,
            args=(child, config.to_dict(), export_registered(config.env.scenario)),
            name="uavoran-evaluation",
            daemon=True,
        )
        self._process.start()
        child.close()
        self.pending = 0

    def submit(self, state: dict[str, torch.Tensor], spec: ModelSpec) -> None:
        """Score the policy network ``spec`` describes with weights ``state``."""
        arrays = {k: v.detach().cpu().numpy().copy() for k, v in state.items()}
        try:
            self._conn.send((arrays, spec.to_dict()))
        except OSError:  # BrokenPipeError among them
            raise RuntimeError(
                f"the evaluation process died (exit code {self._process.exitcode})"
            ) from None
        self.pending += 1

    def ready(self) -> bool:
        """Whether the score of the oldest pending snapshot has arrived (never waits)."""
        return self.pending > 0 and self._conn.poll()

    def result(self) -> EvaluationResult:
        """The score of the oldest pending snapshot, waiting for it if need be."""
        if self.pending == 0:
            raise RuntimeError("no evaluation is pending")
        try:
            message = self._conn.recv()
        except EOFError:
            raise RuntimeError(
                f"the evaluation process died (exit code {self._process.exitcode})"
            ) from None
        self.pending -= 1
        if isinstance(message, str):
            raise RuntimeError(f"the evaluation process failed:\n{message}")
        return EvaluationResult(**message)

    def close(self) -> None:
        """Stop the child (pending scores are dropped)."""
        with contextlib.suppress(BrokenPipeError, OSError):  # the child is gone already
            self._conn.send(None)
        self._process.join(timeout=10.0)
        if self._process.is_alive():
            self._process.terminate()
            self._process.join()
        self._conn.close()

    def __enter__(self) -> EvaluationProcess:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()


def snapshot_policy(
    spec: ModelSpec, state: dict[str, torch.Tensor]
) -> Callable[[np.ndarray], np.ndarray]:
    """The greedy policy of a network snapshot: the network ``spec`` describes, weights
    ``state``."""
    network = inference_network(spec, state)

    def policy(obs: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            return network(torch.as_tensor(obs)).argmax(dim=1).numpy()

    return policy


def _serve(conn: Connection, config_dict: dict[str, Any], scenarios: list[dict[str, Any]]) -> None:
    """The child's loop: register the run's registered scenarios, build the evaluation set,
    then score each snapshot received until ``None`` arrives. A failure is sent back as its
    traceback."""
    try:
        import_registered(scenarios)
        config = TrainConfig.from_dict(config_dict)
        use_cpu_threads(config.run.torch_threads)
        torch.set_flush_denormal(True)
        eval_set = EvaluationSet(config.env, config.run.eval_episodes, config.run.eval_seed)
        while (message := conn.recv()) is not None:
            arrays, spec = message
            state = {k: torch.from_numpy(v) for k, v in arrays.items()}
            result, _ = eval_set.evaluate(snapshot_policy(spec_from_dict(spec), state))
            conn.send(result.to_dict())
    except (EOFError, BrokenPipeError, ConnectionResetError):  # the trainer went away
        pass
    except OSError as exc:
        if "end of file" not in str(exc):  # (EOF in the middle of a message: killed too)
            _send_failure(conn)
    except Exception:
        _send_failure(conn)
    finally:
        conn.close()


def _send_failure(conn: Connection) -> None:
    """Send the failure's traceback back, unless the trainer is gone (then say nothing)."""
    with contextlib.suppress(OSError):
        conn.send(traceback.format_exc())
