"""What importing a part loads: the wire and the Shared Data Layer stay off the learning stack
(no torch, Gymnasium, numba or SciPy), so the store starts fast; the xApp loads torch and the
model package, never the simulator; a config is light to read; ``import uavoran.env``
registers the Gymnasium environment, a plain ``import uavoran`` loads nothing."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

HEAVY = ("torch", "gymnasium", "numba", "scipy")
"""The learning stack: loaded by the env, the agent and the channel models only."""


def loaded_after(statement: str, watched: tuple[str, ...] = HEAVY) -> set[str]:
    """The modules of ``watched`` in ``sys.modules`` after ``statement`` runs in a fresh
    interpreter."""
    report = f"import json, sys\nprint(json.dumps([m for m in {watched!r} if m in sys.modules]))"
    code = f"{statement}\n{report}"
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True
    )
    return set(json.loads(result.stdout.splitlines()[-1]))


@pytest.mark.parametrize(
    "module",
    [
        "uavoran",
        "uavoran.wire",
        "uavoran.wire.messages",
        "services.shared_data_layer.app",
        "services.launcher",
        "services.cli",
        "services.healthcheck",
    ],
)
def test_importing_loads_no_learning_stack(module: str) -> None:
    assert loaded_after(f"import {module}") == set()


def test_the_xapp_loads_torch_and_the_model_package_only() -> None:
    code = (
        "import sys, services.near_rt_ric.app\n"
        "print(sorted(n for n in sys.modules if n.startswith('uavoran.') "
        "and n.split('.')[1] not in ('wire', 'model', 'errors', 'jsonio', 'lattice')))"
    )
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True
    )
    assert result.stdout.strip() == "[]"
    assert loaded_after("import services.near_rt_ric.app") == {"torch"}


@pytest.mark.parametrize("module", ["uavoran.model.policy", "uavoran.model.wire"])
def test_the_model_package_loads_no_simulator(module: str) -> None:
    assert loaded_after(f"import {module}") == {"torch"}


@pytest.mark.parametrize("module", ["uavoran.env.config", "uavoran.agent.config"])
def test_a_config_is_light_to_import(module: str) -> None:
    simulator = ("numba", "scipy", "uavoran.env.core", "uavoran.planner", "uavoran.demand")
    assert loaded_after(f"import {module}", simulator) == set()


def test_importing_the_env_registers_it() -> None:
    code = (
        "import gymnasium, uavoran\n"
        "assert 'uavoran/UavTrajectory-v0' not in gymnasium.registry\n"
        "import uavoran.env\n"
        "assert 'uavoran/UavTrajectory-v0' in gymnasium.registry"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)


def test_the_wire_imports_no_domain_module() -> None:
    code = (
        "import importlib, pkgutil, sys, uavoran.wire\n"
        "for m in pkgutil.iter_modules(uavoran.wire.__path__):\n"
        "    importlib.import_module(f'uavoran.wire.{m.name}')\n"
        "print(sorted(n for n in sys.modules if n.split('.')[:2] not in (['uavoran'], "
        "['uavoran', 'wire']) and n.startswith('uavoran.')))"
    )
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True
    )
    assert result.stdout.strip() == "[]"
