"""A tree learner as a readable artefact: nested thresholds as text, and Graphviz DOT.

Both forms name the features and their units and give every leaf its greedy action by name, so
a learned policy can be read, diffed and drawn (``dot -Tpng tree.dot -o tree.png``). A leaf
whose Q row has several maximal actions lists them all (``"go toward | stop"``); an untouched
leaf (all actions equal) is marked ``untrained``.
"""

from __future__ import annotations

from collections.abc import Sequence

from policies.adapters import FEATURE_NAMES
from policies.dtb import TreeRepresentation
from policies.qlearner import QLearner

__all__ = ["FEATURE_UNITS", "greedy_label", "tree_to_dot", "tree_to_text"]

FEATURE_UNITS: tuple[str, str, str] = ("m", "m", "rad")
"""Units of ``(d1, d2, theta)``."""


def _tree(learner: QLearner) -> TreeRepresentation:
    rep = learner.representation
    if not isinstance(rep, TreeRepresentation):
        raise ValueError(
            f"learner has a {type(rep).__name__}; expected a TreeRepresentation to export"
        )
    return rep


def greedy_label(learner: QLearner, leaf: int, action_names: Sequence[str] | None) -> str:
    """The name(s) of the greedy action(s) in ``leaf`` (``untrained`` when all are equal)."""
    row = learner.table.rows[leaf]
    best = max(row)
    greedy = [a for a, v in enumerate(row) if v == best]
    if len(greedy) == len(row) and len(row) > 1:
        return "untrained"
    names = action_names or [f"action {a}" for a in range(len(row))]
    return " | ".join(names[a] for a in greedy)


def _names(
    tree: TreeRepresentation, feature_names: Sequence[str] | None, units: Sequence[str] | None
) -> tuple[Sequence[str], Sequence[str]]:
    k = tree.n_features
    names = feature_names or (FEATURE_NAMES if k == 3 else [f"x{i}" for i in range(k)])
    unit = units or (FEATURE_UNITS if k == 3 else [""] * k)
    if len(names) != k or len(unit) != k:
        raise ValueError(
            f"feature_names and units need {k} entries each; got {len(names)} and {len(unit)}"
        )
    return names, unit


def _threshold(value: float, unit: str) -> str:
    text = f"{value:.4g}"
    return f"{text} {unit}" if unit else text


def tree_to_text(
    learner: QLearner,
    action_names: Sequence[str] | None = None,
    feature_names: Sequence[str] | None = None,
    units: Sequence[str] | None = None,
) -> str:
    """The tree as nested thresholds, one line per branch, leaves with their greedy action.

    Example (two leaves)::

        theta < 0 rad: approach from the right  [leaf 1]
        theta >= 0 rad: approach from the left  [leaf 2]
    """
    tree = _tree(learner)
    names, unit = _names(tree, feature_names, units)
    data = tree.to_dict()["nodes"]
    lines: list[str] = []

    def walk(node: int, depth: int) -> None:
        nd = data[node]
        if nd["kind"] == "leaf":
            label = f"{greedy_label(learner, node, action_names)}  [leaf {node}]"
            if depth == 0:
                lines.append(f"(one leaf): {label}")
            else:
                lines[-1] += f": {label}"
            return
        dim, thr = nd["dim"], _threshold(nd["threshold"], unit[nd["dim"]])
        for child, op in ((nd["left"], "<"), (nd["right"], ">=")):
            lines.append(f"{'|   ' * depth}{names[dim]} {op} {thr}")
            walk(child, depth + 1)

    walk(0, 0)
    return "\n".join(lines) + "\n"


def tree_to_dot(
    learner: QLearner,
    action_names: Sequence[str] | None = None,
    feature_names: Sequence[str] | None = None,
    units: Sequence[str] | None = None,
    name: str = "tree",
) -> str:
    """The tree as a Graphviz ``digraph``: split nodes as boxes, leaves as ellipses with their
    greedy action; edges labelled with the condition they take."""
    tree = _tree(learner)
    names, unit = _names(tree, feature_names, units)
    data = tree.to_dict()["nodes"]
    lines = [f'digraph "{name}" {{', "  node [fontname=Helvetica];"]

    def walk(node: int) -> None:
        nd = data[node]
        if nd["kind"] == "leaf":
            label = greedy_label(learner, node, action_names).replace('"', "'")
            lines.append(f'  n{node} [shape=ellipse, label="{label}\\nleaf {node}"];')
            return
        dim, thr = nd["dim"], _threshold(nd["threshold"], unit[nd["dim"]])
        lines.append(f'  n{node} [shape=box, label="{names[dim]} < {thr}?"];')
        for child, answer in ((nd["left"], "yes"), (nd["right"], "no")):
            lines.append(f'  n{node} -> n{child} [label="{answer}"];')
            walk(child)

    walk(0)
    lines.append("}")
    return "\n".join(lines) + "\n"
