"""No pickle-based loading anywhere in the library or the services: models are safetensors,
maps are ``.npz`` read with ``allow_pickle=False``, payloads are protobuf. The check reads the
source (AST), so a new ``torch.load`` or ``pickle.loads`` fails it wherever it is added."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SOURCES = sorted(
    p for d in ("uavoran", "services") for p in (ROOT / d).rglob("*.py") if "_pb2" not in p.name
)
PICKLING_MODULES = {"pickle", "cPickle", "dill", "joblib", "shelve", "cloudpickle"}
PICKLING_CALLS = {("torch", "load"), ("pickle", "load"), ("pickle", "loads")}


def _dotted(node: ast.AST) -> tuple[str, ...]:
    parts = []
    while isinstance(node, ast.Attribute):
        parts.append(node.attr)
        node = node.value
    if isinstance(node, ast.Name):
        parts.append(node.id)
    return tuple(reversed(parts))


def _problems(path: Path) -> list[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    found = []
    for node in ast.walk(tree):
        where = f"{path.name}:{getattr(node, 'lineno', 0)}"
        if isinstance(node, ast.Import | ast.ImportFrom):
            names = (
                [a.name for a in node.names]
                if isinstance(node, ast.Import)
                else [node.module or ""]
            )
            found += [f"{where} imports {n}" for n in names if n.split(".")[0] in PICKLING_MODULES]
        if isinstance(node, ast.Call):
            name = _dotted(node.func)
            if name[-2:] in PICKLING_CALLS:
                found.append(f"{where} calls {'.'.join(name)}")
            if name[-1:] == ("load",) and name[:1] in (("np",), ("numpy",)):
                allow = {k.arg: k.value for k in node.keywords}.get("allow_pickle")
                if not (isinstance(allow, ast.Constant) and allow.value is False):
                    found.append(f"{where} calls np.load without allow_pickle=False")
    return found


def test_the_sources_are_found() -> None:
    assert len(SOURCES) > 50


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(ROOT)))
def test_no_pickle_based_loading(path: Path) -> None:
    assert _problems(path) == []


def test_the_check_catches_what_it_looks_for(tmp_path: Path) -> None:
    bad = tmp_path / "probe.py"
    bad.write_text("import pickle\nimport torch\ntorch.load('m.pt')\nnp.load('a.npz')\n")
    assert len(_problems(bad)) == 3
