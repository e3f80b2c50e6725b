"""Observation and state layouts, declared once as data.

A task declares every vector it hands out (each role's observation, the global state) as a
:class:`Layout`: named blocks of columns, each with its meaning and with its bounds and repeat
count written in the task's symbols (``R`` the arena radius, ``D`` its diameter, ``M`` the
number of agents, ...). That one declaration gives

* the Box bounds, once the symbols have values (:meth:`Layout.resolve`, :meth:`Columns.box`);
* the column of every named feature that policies and kernels read (:meth:`Columns.start`,
  :meth:`Layout.fixed_start` for the columns before the first block of variable length);
* the specification table of the env's documentation page (:meth:`Layout.table`).

Expressions are Python arithmetic over the symbols and numbers (``"-R"``, ``"2 * V"``,
``"M - 1"``), evaluated by :func:`evaluate`, which admits nothing else.
"""

from __future__ import annotations

import ast
import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

__all__ = ["Block", "Columns", "Layout", "evaluate"]

FloatArray = NDArray[np.float64]

_OPERATORS = {
    ast.Add: lambda a, b: a + b,
    ast.Sub: lambda a, b: a - b,
    ast.Mult: lambda a, b: a * b,
    ast.Div: lambda a, b: a / b,
}


def evaluate(expression: str, symbols: Mapping[str, float]) -> float:
    """The value of an arithmetic ``expression`` over ``symbols`` (and ``pi``).

    Raises:
        ValueError: the expression uses anything but numbers, symbols, unary minus and
            ``+ - * /``, or a symbol without a value; the message names the expression.
    """

    def value(node: ast.AST) -> float:
        if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)):
            return float(node.value)
        if isinstance(node, ast.Name):
            if node.id == "pi":
                return math.pi
            if node.id not in symbols:
                raise ValueError(
                    f"layout expression {expression!r} uses {node.id!r}, which has no value; "
                    f"known symbols: {sorted(symbols)}"
                )
            return float(symbols[node.id])
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
            return -value(node.operand)
        if isinstance(node, ast.BinOp) and type(node.op) in _OPERATORS:
            return _OPERATORS[type(node.op)](value(node.left), value(node.right))
        raise ValueError(
            f"layout expression {expression!r} is invalid: expected arithmetic (+ - * /) over "
            "numbers and symbols"
        )

    return value(ast.parse(expression, mode="eval").body)


@dataclass(frozen=True)
class Block:
    """Consecutive columns of one meaning: ``width`` columns, repeated ``repeat`` times.

    Attributes:
        name: how policies and kernels find the block (``"d1"``, ``"own_position"``).
        meaning: what a column holds, with its unit, as the documentation states it.
        low, high: the bounds of every column of the block (expressions).
        width: columns per repeat (2 for an x, y pair).
        repeat: how many times the block repeats (an expression, e.g. ``"M - 1"``).
    """

    name: str
    meaning: str
    low: str
    high: str
    width: int = 1
    repeat: str = "1"

    @property
    def fixed(self) -> bool:
        """True when the block's length needs no symbol."""
        return not any(isinstance(n, ast.Name) for n in ast.walk(ast.parse(self.repeat)))


@dataclass(frozen=True)
class Columns:
    """A layout with its symbols' values: bounds as arrays and the column of every block."""

    layout: Layout
    low: FloatArray
    high: FloatArray
    starts: Mapping[str, int]
    lengths: Mapping[str, int]

    @property
    def size(self) -> int:
        """The vector's length."""
        return int(self.low.shape[0])

    def start(self, name: str) -> int:
        """The first column of block ``name``."""
        return self.starts[name]

    def slice(self, name: str) -> slice:
        """The columns of block ``name``."""
        return slice(self.starts[name], self.starts[name] + self.lengths[name])

    def box(self) -> spaces.Box:
        """The float32 Box of these bounds."""
        return spaces.Box(self.low.astype(np.float32), self.high.astype(np.float32))


@dataclass(frozen=True)
class Layout:
    """The blocks of a vector, in order (see the module docstring)."""

    blocks: tuple[Block, ...]

    def __post_init__(self) -> None:
        names = [b.name for b in self.blocks]
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:
            raise ValueError(f"layout blocks must have distinct names; repeated: {twice}")

    def resolve(self, symbols: Mapping[str, float]) -> Columns:
        """The layout's columns for these symbol values."""
        low: list[float] = []
        high: list[float] = []
        starts: dict[str, int] = {}
        lengths: dict[str, int] = {}
        for block in self.blocks:
            repeat = evaluate(block.repeat, symbols)
            if repeat < 0 or repeat != int(repeat):
                raise ValueError(
                    f"block {block.name!r} repeats {block.repeat!r} = {repeat} times: expected "
                    "an integer >= 0"
                )
            count = block.width * int(repeat)
            starts[block.name] = len(low)
            lengths[block.name] = count
            low += [evaluate(block.low, symbols)] * count
            high += [evaluate(block.high, symbols)] * count
        return Columns(self, np.array(low), np.array(high), starts, lengths)

    def fixed_start(self, name: str) -> int:
        """The column of block ``name`` when every block before it has a fixed length (the
        same for every env of the task: what a compiled kernel may take as a constant)."""
        if name not in {b.name for b in self.blocks}:
            raise KeyError(f"no block {name!r}; blocks: {[b.name for b in self.blocks]}")
        column = 0
        for block in self.blocks:
            if block.name == name:
                return column
            if not block.fixed:
                raise ValueError(
                    f"block {name!r} follows {block.name!r}, whose length varies "
                    f"({block.repeat!r}): its column is not fixed"
                )
            column += block.width * int(evaluate(block.repeat, {}))
        raise AssertionError("unreachable: the name was found above")

    def _spans(self) -> list[tuple[str, str]]:
        """Each block's first column and the column after its last, as the documentation
        writes them ("12", "12 + 2 (M - 1)"): a sum of a number and one term per symbol, in
        the order the blocks bring them."""
        terms: dict[str, int] = {}  # "" holds the number
        spans = []
        for block in self.blocks:
            first = _written(terms)
            if block.fixed:
                key, count = "", block.width * int(evaluate(block.repeat, {}))
            else:
                key = block.repeat if block.repeat.isidentifier() else f"({block.repeat})"
                count = block.width
            terms[key] = terms.get(key, 0) + count
            spans.append((first, _written(terms)))
        return spans

    def table(self) -> str:
        """The specification table (Markdown): the columns ``a : b`` (a to b - 1), meaning,
        min and max of every block."""
        rows = ["| columns | meaning | min | max |", "|---|---|---|---|"]
        for block, (first, after) in zip(self.blocks, self._spans(), strict=True):
            if first.isdigit() and after.isdigit():
                index = ", ".join(str(c) for c in range(int(first), int(after)))
            else:
                index = f"{first} : {after}"
            low, high = _shown(block.low), _shown(block.high)
            rows.append(f"| {index} | {block.meaning} | {low} | {high} |")
        return "\n".join(rows)


def _written(terms: Mapping[str, int]) -> str:
    """A sum of ``coefficient * symbol`` terms as text (the number under the key "")."""
    parts = [
        str(c) if symbol == "" else (f"{c} {symbol}" if c != 1 else symbol)
        for symbol, c in terms.items()
        if c
    ]
    return " + ".join(parts) or "0"


def _shown(expression: str) -> str:
    """A bound as the table shows it (``2 * V`` as ``2 V``)."""
    return expression.replace(" * ", " ")
