"""Every JSON the project writes is standard JSON: non-finite numbers become null."""

from __future__ import annotations

import argparse
import json
import math

import numpy as np
import pytest

from uavoran.cli import _emit
from uavoran.jsonio import finite, strict_json


def _strict_loads(text: str):
    def refuse(constant: str):
        raise ValueError(f"not JSON: {constant}")

    return json.loads(text, parse_constant=refuse)


def test_non_finite_numbers_become_null_at_any_depth() -> None:
    value = {
        "gap": math.inf,
        "nested": {"x": [1.5, -math.inf, (math.nan, 2)]},
        "numpy": np.float64("inf"),
        "numpy32": np.float32("nan"),
        "ok": np.float32(0.25),
    }
    text = strict_json(value)
    assert _strict_loads(text) == {
        "gap": None,
        "nested": {"x": [1.5, None, [None, 2]]},
        "numpy": None,
        "numpy32": None,
        "ok": 0.25,
    }
    assert "Infinity" not in text and "NaN" not in text
    assert finite(3) == 3 and finite("inf") == "inf"  # only numbers are touched


def test_the_cli_json_output_is_strict(capsys: pytest.CaptureFixture[str]) -> None:
    _emit(argparse.Namespace(json=True), {"optimality_gap": math.inf, "n": 3}, "text")
    assert _strict_loads(capsys.readouterr().out) == {"n": 3, "optimality_gap": None}
