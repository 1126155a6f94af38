"""What importing a part loads: the wire and the Shared Data Layer stay off the learning stack
(no torch, Gymnasium, numba or SciPy), so the store starts fast; the xApp loads torch and the
model package, never the simulator; a config is light to read; ``import uavoran.env``
registers the Gymnasium environment, a plain ``import uavoran`` loads nothing.

Each import runs in a fresh interpreter of its own; the interpreters run side by side, once
for the module (:func:`loaded`), and the tests read what each one loaded."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor

import pytest

HEAVY = {"torch", "gymnasium", "numba", "scipy"}
"""The learning stack: loaded by the env, the agent and the channel models only."""
SIMULATOR = {"numba", "scipy", "uavoran.env.core", "uavoran.planner", "uavoran.demand"}
"""What only the simulator needs."""
LIGHT = [
    "uavoran",
    "uavoran.wire",
    "uavoran.wire.messages",
    "services.shared_data_layer.app",
    "services.launcher",
    "services.cli",
    "services.healthcheck",
]
"""Modules that load no learning stack."""
MODEL = ["uavoran.model.policy", "uavoran.model.wire"]
"""The model package's top modules, which the xApp imports (its probe covers them)."""
CONFIGS = ["uavoran.env.config", "uavoran.agent.config"]
XAPP = "services.near_rt_ric.app"
EVERY_WIRE_MODULE = (
    "import importlib, pkgutil, uavoran.wire\n"
    "for m in pkgutil.iter_modules(uavoran.wire.__path__):\n"
    "    importlib.import_module(f'uavoran.wire.{m.name}')\n"
)
REGISTERS = (
    "import gymnasium, uavoran\n"
    "assert 'uavoran/UavTrajectory-v0' not in gymnasium.registry\n"
    "import uavoran.env\n"
    "assert 'uavoran/UavTrajectory-v0' in gymnasium.registry\n"
)
PROBES = {
    **{m: f"import {m}\n" for m in [*LIGHT, *CONFIGS, XAPP]},
    "every wire module": EVERY_WIRE_MODULE,
    "the env registers": REGISTERS,
}
"""What each fresh interpreter runs before it reports the modules it holds."""
REPORT = "import json, sys\nprint(json.dumps(sorted(sys.modules)))"


def _run(code: str) -> set[str]:
    result = subprocess.run(
        [sys.executable, "-c", code + REPORT],
        capture_output=True,
        text=True,
        timeout=300,
        check=True,
    )
    return set(json.loads(result.stdout.splitlines()[-1]))


@pytest.fixture(scope="module")
def loaded() -> dict[str, set[str]]:
    """The modules each probe's interpreter held, by probe (all run side by side)."""
    with ThreadPoolExecutor(os.cpu_count() or 2) as pool:
        futures = {name: pool.submit(_run, code) for name, code in PROBES.items()}
        return {name: future.result() for name, future in futures.items()}


def uavoran_modules(modules: set[str], besides: tuple[str, ...] = ()) -> set[str]:
    """The ``uavoran.*`` modules among ``modules`` outside the packages ``besides``."""
    return {n for n in modules if n.startswith("uavoran.") and n.split(".")[1] not in besides}


@pytest.mark.parametrize("module", LIGHT)
def test_importing_loads_no_learning_stack(loaded: dict[str, set[str]], module: str) -> None:
    assert loaded[module] & HEAVY == set()


def test_the_xapp_loads_torch_and_the_model_package_only(loaded: dict[str, set[str]]) -> None:
    modules = loaded[XAPP]
    assert modules & HEAVY == {"torch"}
    assert uavoran_modules(modules, ("wire", "model", "errors", "jsonio", "lattice")) == set()


def test_the_model_package_loads_no_simulator(loaded: dict[str, set[str]]) -> None:
    modules = loaded[XAPP]
    assert set(MODEL) <= modules
    assert modules & (HEAVY | SIMULATOR) == {"torch"}


@pytest.mark.parametrize("module", CONFIGS)
def test_a_config_is_light_to_import(loaded: dict[str, set[str]], module: str) -> None:
    assert loaded[module] & SIMULATOR == set()


def test_importing_the_env_registers_it(loaded: dict[str, set[str]]) -> None:
    assert "uavoran.env" in loaded["the env registers"]  # its asserts passed


def test_the_wire_imports_no_domain_module(loaded: dict[str, set[str]]) -> None:
    assert uavoran_modules(loaded["every wire module"], ("wire",)) == set()
