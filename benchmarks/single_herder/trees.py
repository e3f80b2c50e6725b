"""Every tree policy of a run as text and Graphviz DOT, and the smallest tree that works.

Writes ``<out>/policies/tree_<job>.txt`` and ``.dot`` (``<job>`` as the job folder's name, e.g.
``tree_AA_DTB-value_seed0.txt``) for every job whose learner is a tree, from the saved policy,
so jobs loaded from earlier invocations are exported too.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from herd_marl.actions import ABSTRACT_COMMANDS
from policies import QLearner, TreeRepresentation, load
from policies.export import tree_to_dot, tree_to_text

from .job import policy_path

__all__ = ["export_trees", "smallest_tree_markdown", "smallest_working_tree"]


def export_trees(out: Path, results: list[dict[str, Any]]) -> dict[tuple[str, int], Path]:
    """Write the text and DOT form of every tree policy; returns ``{(method, seed): txt path}``."""
    written: dict[tuple[str, int], Path] = {}
    for r in results:
        path = policy_path(out, r["method"], r["seed"])
        learner = load(path)
        if not isinstance(learner, QLearner) or not isinstance(
            learner.representation, TreeRepresentation
        ):
            continue
        stem = path.with_name(f"tree_{path.stem}")
        txt = stem.with_suffix(".txt")
        txt.write_text(tree_to_text(learner, ABSTRACT_COMMANDS))
        stem.with_suffix(".dot").write_text(
            tree_to_dot(learner, ABSTRACT_COMMANDS, name=f"{r['method']} seed {r['seed']}")
        )
        written[(r["method"], r["seed"])] = txt
    return written


def smallest_working_tree(
    results: list[dict[str, Any]], which: str, threshold: float = 0.9
) -> dict[str, Any] | None:
    """The tree job with the fewest leaves whose greedy success is at least ``threshold`` on
    both start kinds of the ``which`` evaluation set (None if no tree reaches it)."""
    best = None
    for r in results:
        if not r.get("tree"):
            continue
        rates = [
            r["evaluation"][f"{which}_{k}"]["success_rate"]
            for k in ("constrained", "unconstrained")
        ]
        if min(rates) < threshold:
            continue
        leaves = r["representation"]["leaves"]
        if best is None or leaves < best["representation"]["leaves"]:
            best = r
    return best


def smallest_tree_markdown(
    results: list[dict[str, Any]], trees: dict[tuple[str, int], Path], which: str
) -> str | None:
    """The smallest working tree (see :func:`smallest_working_tree`) as a Markdown block: one
    line naming the job, its size and its greedy success, then the tree as text."""
    best = smallest_working_tree(results, which)
    if best is None or (best["method"], best["seed"]) not in trees:
        return None
    rates = [
        best["evaluation"][f"{which}_{k}"]["success_rate"] for k in ("constrained", "unconstrained")
    ]
    label = which.replace("_", "-")
    head = (
        f"Smallest tree with greedy success >= 0.9 on both {label} start sets: "
        f"{best['method']} seed {best['seed']}, {best['representation']['leaves']} leaves, "
        f"{rates[0]:.3f} constrained / {rates[1]:.3f} unconstrained, "
        f"{sum(c['success'] for c in best['cases'])} of 6 cases."
    )
    text = trees[(best["method"], best["seed"])].read_text()
    return f"{head}\n\n```\n{text}```\n"
