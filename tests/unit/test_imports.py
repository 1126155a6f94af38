"""What importing a part loads: the wire and the Shared Data Layer stay off the learning stack
(no torch, Gymnasium, numba or SciPy), so the store starts fast; ``import uavoran.env``
registers the Gymnasium environment, a plain ``import uavoran`` loads nothing."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

HEAVY = ("torch", "gymnasium", "numba", "scipy")
"""The learning stack: loaded by the env, the agent and the channel models only."""


def loaded_after(statement: str) -> set[str]:
    """The modules of :data:`HEAVY` in ``sys.modules`` after ``statement`` runs in a fresh
    interpreter."""
    report = f"import json, sys\nprint(json.dumps([m for m in {HEAVY!r} if m in sys.modules]))"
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
