"""docs/commands.md and the parsers agree: every default the command table writes
(``[--tolerance-m 30]``) is the option's default in ``--help``, and every option it names
exists."""

from __future__ import annotations

import argparse
import re
from pathlib import Path

from services.cli import build_system_parser

DOC = Path(__file__).parents[2] / "docs" / "commands.md"
OPTION = re.compile(r"\[(--[a-z0-9-]+)(?: ([^\]\[|]+?))?\]")
PLACEHOLDER = re.compile(r"^[A-Z][A-Z0-9_:,.=-]*$|\.\.\.|\.(json|npz|png|toml)$")


def _commands() -> list[tuple[list[str], str]]:
    """(command words, the rest of its usage) of each row of the command table."""
    rows = []
    for line in DOC.read_text().splitlines():
        match = re.match(r"^\| `uavoran ([^`]+)` \|", line)
        if match:
            usage = match.group(1).replace("\\|", "|")
            words = []
            for word in usage.split():
                if word.startswith(("-", "[")) or not re.fullmatch(r"[a-z][a-z0-9-]*", word):
                    break
                words.append(word)
            rows.append((words, usage))
    return rows


def _subparser(parser: argparse.ArgumentParser, words: list[str]) -> argparse.ArgumentParser:
    for word in words:
        sub = next((a for a in parser._actions if isinstance(a, argparse._SubParsersAction)), None)
        if sub is None or word not in sub.choices:
            break
        parser = sub.choices[word]
    return parser


def _same(documented: str, default: object) -> bool:
    if isinstance(default, bool):
        return documented.lower() == str(default).lower()
    if isinstance(default, int | float):
        try:
            return float(documented.replace("**", "e")) == float(default)
        except ValueError:
            return False
    if isinstance(default, list | tuple):
        return documented.split(",") == [str(v) for v in default]
    return documented == str(default)


def _number_or_text(text: str) -> object:
    try:
        return float(text)
    except ValueError:
        return text


def test_every_documented_default_is_the_parsers() -> None:
    parser = build_system_parser()
    checked, wrong = 0, []
    for words, usage in _commands():
        command = _subparser(parser, words)
        options = {s: a for a in command._actions for s in a.option_strings}
        for name, value in OPTION.findall(usage):
            if name not in options:
                wrong.append(f"uavoran {' '.join(words)}: no option {name}")
                continue
            if not value or PLACEHOLDER.search(value.strip()):
                continue  # a placeholder (N, DIR, HOST:PORT), not a default
            checked += 1
            action = options[name]
            if action.default is None:  # taken from elsewhere: its help must say the value
                said = re.search(  # ("default 256", or "default $VARIABLE, else 8000")
                    r"default:? (?:\$\w+, else )?([\w.,-]+?)[;)]", action.help or ""
                )
                if said is None or not _same(value.strip(), _number_or_text(said.group(1))):
                    wrong.append(
                        f"uavoran {' '.join(words)} {name}: doc {value!r}, help {action.help!r}"
                    )
            elif not _same(value.strip(), action.default):
                wrong.append(
                    f"uavoran {' '.join(words)} {name}: doc {value!r}, parser {action.default!r}"
                )
    assert not wrong, "\n".join(wrong)
    assert checked >= 25  # (the table writes that many defaults)
