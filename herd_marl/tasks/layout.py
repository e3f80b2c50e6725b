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
from dataclasses import dataclass, field

import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

__all__ = ["Block", "Columns", "Layout", "Record", "evaluate", "fill_tables"]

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


def _fixed(expression: str) -> bool:
    """True when ``expression`` names no symbol."""
    return not any(isinstance(n, ast.Name) for n in ast.walk(ast.parse(expression)))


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
        return _fixed(self.repeat)

    def bounds(self, symbols: Mapping[str, float]) -> tuple[list[float], list[float]]:
        """(low, high) of one repeat's columns."""
        low, high = evaluate(self.low, symbols), evaluate(self.high, symbols)
        return [low] * self.width, [high] * self.width


@dataclass(frozen=True)
class Record:
    """A record of several fields (each a one-repeat :class:`Block`), repeated ``repeat``
    times: one record per prey of the hunters' observation, say. The field of record r is
    found at ``start(name) + r * width + field_offset(field)``."""

    name: str
    meaning: str
    fields: tuple[Block, ...]
    repeat: str = "1"

    def __post_init__(self) -> None:
        bad = [f.name for f in self.fields if f.repeat != "1"]
        if bad:
            raise ValueError(f"record {self.name!r}: fields {bad} must not repeat on their own")

    @property
    def width(self) -> int:
        """Columns per record."""
        return sum(f.width for f in self.fields)

    @property
    def fixed(self) -> bool:
        """True when the record's length needs no symbol."""
        return _fixed(self.repeat)

    def field_offset(self, field: str) -> int:
        """The column of ``field`` inside one record."""
        offset = 0
        for f in self.fields:
            if f.name == field:
                return offset
            offset += f.width
        raise KeyError(f"record {self.name!r} has no field {field!r}")

    def bounds(self, symbols: Mapping[str, float]) -> tuple[list[float], list[float]]:
        """(low, high) of one record's columns."""
        low: list[float] = []
        high: list[float] = []
        for f in self.fields:
            a, b = f.bounds(symbols)
            low += a
            high += b
        return low, high


Part = Block | Record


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
    """The blocks (and records) of a vector, in order (see the module docstring).

    Attributes:
        blocks: the parts, in column order.
        notation: how the documentation writes each symbol (``{"V": "2 v_h"}``); a symbol
            left out is written as its name.
    """

    blocks: tuple[Part, ...]
    notation: Mapping[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        names = [b.name for b in self.blocks]
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:
            raise ValueError(f"layout blocks must have distinct names; repeated: {twice}")

    def part(self, name: str) -> Part:
        """The block or record called ``name``."""
        for block in self.blocks:
            if block.name == name:
                return block
        raise KeyError(f"no block {name!r}; blocks: {[b.name for b in self.blocks]}")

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
            starts[block.name] = len(low)
            lengths[block.name] = block.width * int(repeat)
            one_low, one_high = block.bounds(symbols)
            low += one_low * int(repeat)
            high += one_high * int(repeat)
        return Columns(self, np.array(low), np.array(high), starts, lengths)

    def fixed_start(self, name: str) -> int:
        """The column of block ``name`` when every block before it has a fixed length (the
        same for every env of the task: what a compiled kernel may take as a constant)."""
        self.part(name)
        column = 0
        for block in self.blocks:
            if block.name == name:
                break
            if not block.fixed:
                raise ValueError(
                    f"block {name!r} follows {block.name!r}, whose length varies "
                    f"({block.repeat!r}): its column is not fixed"
                )
            column += block.width * int(evaluate(block.repeat, {}))
        return column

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
        """The specification table (Markdown, bounds as MyST math): the columns ``a : b``
        (a to b - 1), meaning, min and max of every block; a record's fields follow it, at
        their columns within one record."""
        rows = ["| columns | meaning | min | max |", "|---|---|---|---|"]
        for block, (first, after) in zip(self.blocks, self._spans(), strict=True):
            if first.isdigit() and after.isdigit():
                index = ", ".join(str(c) for c in range(int(first), int(after)))
            else:
                index = f"{first} : {after}"
            if isinstance(block, Record):
                rows.append(
                    f"| {index} | {block.meaning}: {block.repeat} records of {block.width} "
                    "columns | | |"
                )
                for f in block.fields:
                    offset = block.field_offset(f.name)
                    inner = ", ".join(f"+{c}" for c in range(offset, offset + f.width))
                    rows.append(
                        f"| {inner} | {f.meaning} | {self._math(f.low)} | {self._math(f.high)} |"
                    )
                continue
            low, high = self._math(block.low), self._math(block.high)
            rows.append(f"| {index} | {block.meaning} | {low} | {high} |")
        return "\n".join(rows)

    def _math(self, expression: str) -> str:
        """A bound as MyST inline math, symbols in the layout's notation (``$-2 v_h$``)."""
        tree = ast.parse(expression, mode="eval").body

        def text(node: ast.AST) -> str:
            if isinstance(node, ast.Constant):
                return f"{node.value:g}"
            if isinstance(node, ast.Name):
                return "\\pi" if node.id == "pi" else self.notation.get(node.id, node.id)
            if isinstance(node, ast.UnaryOp):
                return f"-{text(node.operand)}"
            if isinstance(node, ast.BinOp):
                symbol = {ast.Add: " + ", ast.Sub: " - ", ast.Mult: " ", ast.Div: " / "}
                return f"{text(node.left)}{symbol[type(node.op)]}{text(node.right)}"
            raise ValueError(f"layout expression {expression!r} is invalid")

        return f"${text(tree)}$"


def _written(terms: Mapping[str, int]) -> str:
    """A sum of ``coefficient * symbol`` terms as text (the number under the key "")."""
    parts = [
        str(c) if symbol == "" else (f"{c} {symbol}" if c != 1 else symbol)
        for symbol, c in terms.items()
        if c
    ]
    return " + ".join(parts) or "0"


def fill_tables(doc: str, layouts: Mapping[str, Layout]) -> str:
    """``doc`` with each marker ``{{NAME table}}`` replaced by the table of ``layouts[NAME]``:
    how an env module's docstring (its specification, rendered on its documentation page)
    states its observation and state layouts without a hand-kept copy.

    Raises:
        ValueError: a layout has no marker in ``doc``, or a marker names no layout.
    """
    for name, layout in layouts.items():
        marker = f"{{{{{name} table}}}}"
        if marker not in doc:
            raise ValueError(f"the docstring has no {marker} for the {name!r} layout")
        doc = doc.replace(marker, layout.table())
    if "{{" in doc:
        left = doc[doc.index("{{") :].split("}}", 1)[0] + "}}"
        raise ValueError(f"the docstring's marker {left} names no layout; given: {list(layouts)}")
    return doc
