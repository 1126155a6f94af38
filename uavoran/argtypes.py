"""Command-line number types that are checked as the line is parsed: a bad value is one line
from argparse (``error: argument --x: ...``) and exit status 2, before any work starts."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable


def at_least(low: int, at_most: int | None = None) -> Callable[[str], int]:
    """An integer type accepting ``low <= n`` (and ``n <= at_most`` if given)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if value < low or (at_most is not None and value > at_most):
            bound = f"between {low} and {at_most}" if at_most is not None else f">= {low}"
            raise argparse.ArgumentTypeError(f"{value} is not {bound}")
        return value

    parse.__name__ = "integer"  # argparse names the type in its messages
    return parse


def real(
    low: float = -math.inf, *, above: float | None = None, at_most: float | None = None
) -> Callable[[str], float]:
    """A finite float type accepting ``value >= low`` (or ``value > above`` if given), and
    ``value <= at_most`` if given."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
        if above is not None and value <= above:
            raise argparse.ArgumentTypeError(f"{value:g} is not > {above:g}")
        if value < low:
            raise argparse.ArgumentTypeError(f"{value:g} is not >= {low:g}")
        if at_most is not None and value > at_most:
            raise argparse.ArgumentTypeError(f"{value:g} is not <= {at_most:g}")
        return value

    parse.__name__ = "number"
    return parse


IMAGE_SUFFIXES = (".png", ".pdf", ".svg", ".jpg", ".jpeg")
"""What a picture the commands draw may be written as."""


def image_path(text: str) -> str:
    """A path to draw a picture to: an image suffix, and a folder that exists (or can be
    made) under it, checked before any work."""
    from pathlib import Path

    path = Path(text)
    if path.suffix.lower() not in IMAGE_SUFFIXES:
        raise argparse.ArgumentTypeError(
            f"{text!r} is no picture file name: end it in {', '.join(IMAGE_SUFFIXES)}"
        )
    parent = path.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir() or "\x00" in text:
        raise argparse.ArgumentTypeError(f"{text!r}: its folder cannot be made here")
    return text


image_path.__name__ = "picture path"
