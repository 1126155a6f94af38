"""Names that become file names: checked, and the file kept inside its directory.

Names reach the file system only here: a scenario's cached or shipped radio map. Every one
of them comes from the library's own tables (``uavoran.env.scenarios.SCENARIOS``), yet
:func:`child` checks again, so a name from outside (REST, Zenoh) can never lead elsewhere.
"""

from __future__ import annotations

import re
from pathlib import Path

from uavoran.errors import UserError

NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.-]{0,127}")
"""A plain file-name stem: letters, digits, ``_ . -``, not starting with a dot, at most 128."""


def child(root: Path, name: str, suffix: str = "") -> Path:
    """``root / (name + suffix)`` for a plain ``name`` (:data:`NAME`, no ``..``) whose
    resolved path, symbolic links followed, lies inside ``root``; a :class:`UserError`
    otherwise (a path, ``..``, a NUL or control character, a link leading out)."""
    if not NAME.fullmatch(name) or ".." in name:
        raise UserError(
            f"invalid name {name[:40]!r}: letters, digits, _ . - only, not starting with a dot"
        )
    path = root / f"{name}{suffix}"
    if not path.resolve().is_relative_to(root.resolve()):
        raise UserError(f"{path} leads outside {root}")
    return path
