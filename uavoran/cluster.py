"""Ray, joined once for everything that runs tasks on it (the studies' runs, the rApp's
training jobs): the cluster at an address, or a local Ray started for the session, and the
one kind of task both submit (one CPU, never retried by Ray itself)."""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any


@contextmanager
def ray_session(
    address: str | None, *, local_cpus: int = 1, log_to_driver: bool = True
) -> Iterator[Any]:
    """The ``ray`` module, joined to the cluster at ``address``, or with ``address`` None to a
    local Ray of ``local_cpus`` CPUs started here; left when the block ends, if this call
    joined it (a Ray this process had already joined is used as it is and left joined)."""
    import ray

    joined = ray.is_initialized()
    if not joined:
        kw: dict[str, Any] = {"logging_level": logging.WARNING, "log_to_driver": log_to_driver}
        if address is None:
            kw |= {"address": "local", "num_cpus": local_cpus, "include_dashboard": False}
            # Ray starts its workers at niceness 15: on a machine with other work they
            # would wait behind it, where this machine's own processes never did
            kw["_system_config"] = {"worker_niceness": 0}
        else:
            kw["address"] = address
        ray.init(**kw)
    try:
        yield ray
    finally:
        if not joined:
            ray.shutdown()


def one_cpu_task(ray: Any, function: Callable[..., Any]) -> Any:
    """``function`` as a Ray task of one CPU that Ray never retries (the callers decide)."""
    return ray.remote(num_cpus=1, max_retries=0)(function)


def cluster_cpus(ray: Any) -> int:
    """The CPUs of the joined cluster (at least 1)."""
    return max(1, int(ray.cluster_resources().get("CPU", 1)))
