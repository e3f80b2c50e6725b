"""``--help`` of every benchmark and every example: each option has help text, and each option
whose default is not None or False shows that default.

The parser of each command line is the one its ``main()`` builds:
``ArgumentParser.parse_known_args`` (which ``parse_args`` calls) is replaced by one that hands
the parser back instead of parsing, so nothing runs after the parser is built. Benchmarks and
examples are found by scanning their folders, so a new one is checked without being listed
here. An example whose optional extra is not installed cannot build its parser (it ends naming
the extra); its options are then checked from its source instead
(:func:`test_every_add_argument_call_has_help`).
"""

from __future__ import annotations

import argparse
import ast
import importlib
import sys
from typing import Any

import pytest
from _examples import ROOT, load_example

BENCHMARKS = sorted(
    ".".join(path.relative_to(ROOT).with_suffix("").parts)
    for path in (ROOT / "benchmarks").rglob("*.py")
    if 'if __name__ == "__main__":' in path.read_text()
)
EXAMPLES = sorted(path.stem for path in (ROOT / "examples").glob("*.py"))
SOURCES = sorted(
    path
    for folder in ("benchmarks", "examples")
    for path in (ROOT / folder).rglob("*.py")
    if "ArgumentParser(" in path.read_text()
)


class _Built(Exception):
    """Raised in place of parsing: carries the parser that ``main()`` built."""

    def __init__(self, parser: argparse.ArgumentParser) -> None:
        super().__init__("parser built")
        self.parser = parser


def _built_parser(call: Any, monkeypatch: pytest.MonkeyPatch) -> argparse.ArgumentParser:
    """The parser that ``call()`` builds and would parse with."""

    def hand_back(self: argparse.ArgumentParser, *args: Any, **kwargs: Any) -> None:
        raise _Built(self)

    monkeypatch.setattr(argparse.ArgumentParser, "parse_known_args", hand_back)
    monkeypatch.setattr(sys, "argv", ["prog"])
    with pytest.raises(_Built) as built:
        call()
    return built.value.parser


def _problems(parser: argparse.ArgumentParser) -> list[str]:
    """Options of ``parser`` without help text, or whose help hides a default."""
    formatter = parser._get_formatter()
    found = []
    for action in parser._actions:
        if isinstance(action, argparse._HelpAction):
            continue
        name = "/".join(action.option_strings) or action.dest
        if not action.help or action.help == argparse.SUPPRESS:
            found.append(f"{name}: no help text")
            continue
        shown = formatter._expand_help(action)
        if action.default not in (None, False, argparse.SUPPRESS) and "default" not in shown:
            found.append(f"{name}: default {action.default!r} not shown in {shown!r}")
    return found


def test_the_scan_finds_the_command_lines():
    assert "benchmarks.single_herder.__main__" in BENCHMARKS
    assert {"benchmarks.throughput", "benchmarks.multi_herder"} <= set(BENCHMARKS)
    assert {"q_learning", "heuristic_demo", "cleanrl_ippo"} <= set(EXAMPLES)


@pytest.mark.parametrize("module", BENCHMARKS)
def test_benchmark_help_shows_every_default(module, monkeypatch):
    main = importlib.import_module(module).main
    parser = _built_parser(main, monkeypatch)
    assert parser._actions[1:], f"{module}: a parser without options"
    assert _problems(parser) == []


@pytest.mark.parametrize("name", EXAMPLES)
def test_example_help_shows_every_default(name, monkeypatch):
    try:
        example = load_example(name)
    except SystemExit as ended:  # the script names its missing extra
        pytest.skip(f"examples/{name}.py: {ended.code}")
    entry = getattr(example, "parse_args", None) or example.main
    parser = _built_parser(entry, monkeypatch)
    assert parser._actions[1:], f"examples/{name}.py: a parser without options"
    assert _problems(parser) == []


def _add_argument_calls(tree: ast.AST) -> list[ast.Call]:
    return [
        node
        for node in ast.walk(tree)
        if isinstance(node, ast.Call)
        and isinstance(node.func, ast.Attribute)
        and node.func.attr == "add_argument"
    ]


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_every_add_argument_call_has_help(path):
    """From the source, so that it holds for examples whose extra is not installed too: every
    ``add_argument`` call passes ``help=``, and every parser shows its defaults."""
    tree = ast.parse(path.read_text())
    calls = _add_argument_calls(tree)
    assert calls, f"{path.name}: builds a parser without arguments"
    missing = [
        f"line {call.lineno}" for call in calls if not any(k.arg == "help" for k in call.keywords)
    ]
    assert missing == [], f"{path.name}: add_argument without help= at {missing}"
    parsers = [
        node
        for node in ast.walk(tree)
        if isinstance(node, ast.Call)
        and isinstance(node.func, ast.Attribute)
        and node.func.attr == "ArgumentParser"
    ]
    for parser in parsers:
        formatter = next((k.value for k in parser.keywords if k.arg == "formatter_class"), None)
        assert isinstance(formatter, ast.Attribute), f"{path.name} line {parser.lineno}"
        assert formatter.attr == "ArgumentDefaultsHelpFormatter", f"{path.name} {parser.lineno}"


def test_single_herder_help_names_its_defaults(capsys):
    """What the user saw: the defaults of --trials, --seeds and --workers in --help."""
    from benchmarks.single_herder.__main__ import _parser

    with pytest.raises(SystemExit) as ended:
        _parser().parse_args(["--help"])
    assert ended.value.code == 0
    shown = " ".join(capsys.readouterr().out.split())  # undo the line wrapping
    assert "training trials per job (default: 15000)" in shown
    assert "(default: [0])" in shown
    assert "(default: the number of CPUs," in shown
