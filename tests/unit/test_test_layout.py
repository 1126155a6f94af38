"""The tests' own layout: shared helpers come from ``tests.support`` only; no test module
imports another test module or a conftest (fixtures reach tests through conftest files)."""

from __future__ import annotations

import ast
from pathlib import Path

TESTS = Path(__file__).resolve().parents[1]


def test_tests_import_helpers_from_tests_support_only() -> None:
    wrong = []
    for path in TESTS.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("tests"):
                module = node.module or ""
                if module != "tests.support" and not module.startswith("tests.support."):
                    wrong.append(f"{path.relative_to(TESTS)}:{node.lineno} imports {module}")
    assert wrong == []
