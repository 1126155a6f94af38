"""Strict JSON for every file and output the project writes: no ``NaN`` or ``Infinity``
(which strict parsers, Node and the JSON standard refuse). A non-finite number is written as
``null``: a figure that does not exist, such as the optimality gap of a policy that reached
the target in no episode, or a milestone a run never got to."""

from __future__ import annotations

import json
import math
from typing import Any


def finite(value: Any) -> Any:
    """``value`` with every non-finite float (numpy's included) replaced by ``None``, in
    nested dicts, lists and tuples."""
    if isinstance(value, float):  # numpy.float64 is a float
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [finite(v) for v in value]
    if hasattr(value, "dtype") and getattr(value, "shape", None) == ():  # numpy scalars
        return finite(value.item())
    return value


def strict_json(value: Any, *, indent: int | None = None, sort_keys: bool = True) -> str:
    """``value`` as standard JSON, non-finite numbers as ``null`` (:func:`finite`); values
    JSON does not know (paths, say) as their ``str``."""
    return json.dumps(
        finite(value), indent=indent, sort_keys=sort_keys, default=str, allow_nan=False
    )
