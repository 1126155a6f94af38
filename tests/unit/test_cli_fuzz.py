"""No traceback from any input, found by a machine: every option of every command is given
hostile values (negative, zero, huge, NaN, infinite, empty, wrong type, a file that is not
there), seeded. Each value either parses or is refused by argparse as one ``error:`` line
with exit status 2; and the commands cheap enough to run whole (``plan``, ``demand``,
``radiomap generate`` / ``plot`` / ``import-p2m``, ``evaluate``) end with
status 0 or 2 and, on 2, one ``error:`` line, never a traceback."""

from __future__ import annotations

import argparse
import random
from pathlib import Path

import pytest

from services.cli import build_system_parser, main

HOSTILE = (
    "-1", "0", "-0", "1e309", "-1e309", "nan", "inf", "", " ", "abc", "1,2,3", ",", "0x10",
    "99999999999999999999", "1.5", "-5,10", "nan,nan", "1e-320", "\x00", "../../etc/passwd",
    "/nonexistent/file.npz",
)  # fmt: skip
"""Values every option is given."""
SEED = 0
RUN_WHOLE = {
    ("plan",): ["--scenario", "env1", "--start", "100,100", "--target", "1500,1500"],
    ("demand",): ["--scenario", "env1", "--users", "{users}"],
    ("radiomap", "generate"): ["--scenario", "env1", "--out", "{tmp}/m.npz"],
    ("radiomap", "plot"): ["env1", "--out", "{tmp}/p.png"],
    ("radiomap", "import-p2m"): ["{p2m}", "--out", "{tmp}/i.npz"],
    ("evaluate",): ["mlp-generalist", "--scenario", "env1", "--episodes", "2"],
}
"""Commands run whole, each with valid arguments that a hostile option then replaces."""
CASES_PER_COMMAND = 12
"""Hostile (option, value) pairs run whole per command (seeded draw)."""


def _commands(parser: argparse.ArgumentParser, words: tuple[str, ...] = ()):
    """(command words, its parser) of every leaf command."""
    sub = next((a for a in parser._actions if isinstance(a, argparse._SubParsersAction)), None)
    if sub is None:
        yield words, parser
        return
    for name, child in sub.choices.items():
        yield from _commands(child, (*words, name))


def _valued_options(parser: argparse.ArgumentParser) -> list[argparse.Action]:
    return [a for a in parser._actions if a.option_strings and a.nargs != 0 and a.dest != "help"]


def test_every_option_refuses_a_hostile_value_as_argparse_does() -> None:
    checked = 0
    for words, parser in _commands(build_system_parser()):
        for action in _valued_options(parser):
            convert = action.type if callable(action.type) else None
            if convert is None:
                continue
            for value in HOSTILE:
                try:
                    convert(value)
                except (argparse.ArgumentTypeError, TypeError, ValueError) as exc:
                    # argparse turns these three into "error: argument ...", exit 2
                    assert str(exc).strip() or isinstance(exc, TypeError | ValueError), (
                        words,
                        action.dest,
                        value,
                    )
                except Exception as exc:  # anything else would be a traceback
                    pytest.fail(
                        f"uavoran {' '.join(words)} {action.option_strings[0]} {value!r}: {exc!r}"
                    )
                checked += 1
    assert checked > 500


@pytest.mark.slow
@pytest.mark.parametrize("words", sorted(RUN_WHOLE), ids=" ".join)
def test_cheap_commands_end_0_or_2_with_one_error_line_on_hostile_options(
    words: tuple[str, ...],
    capsys: pytest.CaptureFixture[str],
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.chdir(tmp_path)  # a hostile value may be a relative path an output is written to
    parser = dict(_commands(build_system_parser()))[words]
    base = valid_arguments(words, tmp_path)
    options = [a.option_strings[0] for a in _valued_options(parser) if a.dest != "out"]
    rng = random.Random(f"{SEED}-{' '.join(words)}")
    cases = [(rng.choice(options), rng.choice(HOSTILE)) for _ in range(CASES_PER_COMMAND)]
    for option, value in cases:
        argv = [*words, *_replaced(base, option, value)]
        try:
            status = main(argv)
        except SystemExit as exc:  # argparse's own refusal
            status = exc.code
        err = capsys.readouterr().err
        assert "Traceback" not in err, (argv, err[-2000:])
        assert status in (0, 2), (argv, status, err[-2000:])
        if status == 2:
            lines = [line for line in err.splitlines() if line.strip()]
            assert lines and (lines[-1].startswith("error:") or ": error: " in lines[-1]), (
                argv,
                err[-2000:],
            )


def valid_arguments(words: tuple[str, ...], folder: Path) -> list[str]:
    """``RUN_WHOLE[words]`` with its input files written in ``folder``."""
    users = folder / "users.json"
    users.write_text("[[1500, 1500], [1510, 1490]]")
    p2m = folder / "city_tx1.p2m"
    rows = [(i * 4 + j + 1, 2.5 + 5 * j, 2.5 + 5 * i) for i in range(3) for j in range(4)]
    p2m.write_text(
        "# Wireless InSite receiver set\n# <Receiver> X Y Z Distance Power Phase\n"
        + "".join(f"{rid} {x:g} {y:g} 80 100 -60.0 0\n" for rid, x, y in rows)
    )
    return [a.format(tmp=folder, users=users, p2m=p2m) for a in RUN_WHOLE[words]]


def _replaced(base: list[str], option: str, value: str) -> list[str]:
    """``base`` with ``option`` set to ``value`` (replaced where ``base`` gives it)."""
    args = list(base)
    if option in args:
        i = args.index(option)
        args[i + 1] = value
        return args
    return [*args, f"{option}={value}"]
