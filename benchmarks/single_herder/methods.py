"""The benchmark's methods: CA, AA, AA+DTB and the tree variants, as one Q-learner each.

A method is an action type plus a state representation; the Q-learning agent is the same
:class:`policies.QLearner` for all of them. Tree variants are named ``AA+DTB:<variant>`` and
switch on one of the options of :class:`policies.TreeRepresentation` (off in the literal
reading, docs/design.md, "DTB: the literal reading of Table I").
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from policies import GridRepresentation, QLearner, TreeRepresentation

__all__ = ["DEFAULT_METHODS", "METHODS", "Method", "make_learner", "parse_methods"]


@dataclass(frozen=True)
class Method:
    """A learner configuration: the env's action type and the state representation."""

    name: str
    action_type: str
    n_actions: int
    representation: str  # "grid", "tree" or "distilled"
    tree_options: dict[str, Any] = field(default_factory=dict)
    description: str = ""
    teacher: str | None = None
    """For ``"distilled"``: the method whose trained policy is distilled."""
    learner_options: dict[str, Any] = field(default_factory=dict)
    """Extra :class:`policies.QLearner` arguments of this method (e.g. ``trace_decay``)."""
    prune: bool = False
    """Tree methods: after training, merge sibling leaves that agree on the greedy action (the
    policy is unchanged; the tree is reported at the size its policy needs)."""


_VALUE_RULE: dict[str, Any] = {
    "split_rule": "value",
    "value_target": "model",
    "buffer_size": 5000,
    "value_delta": 1.0,
    "value_cost": 0.1,
}
"""The tree options of ``AA+DTB:value``, the model-based value rule (chosen on validation)."""


def _value_method(
    name: str,
    description: str,
    learner_options: dict[str, Any] | None = None,
    **tree_changes: Any,
) -> Method:
    """``AA+DTB:value`` or a variant of it (other tree options or learner options), pruned."""
    return Method(
        name,
        "abstract",
        6,
        "tree",
        {**_VALUE_RULE, **tree_changes},
        description,
        learner_options=learner_options or {},
        prune=True,
    )


METHODS: dict[str, Method] = {
    m.name: m
    for m in (
        Method("CA", "concrete", 33, "grid", description="16x16x32 grid, 33 concrete actions"),
        Method("AA", "abstract", 6, "grid", description="16x16x32 grid, 6 abstract actions"),
        Method("AA+DTB", "abstract", 6, "tree", description="decision tree, literal Table I"),
        Method(
            "AA:distilled",
            "abstract",
            6,
            "distilled",
            description="AA's greedy policy distilled into a CART tree with DAgger rounds, "
            "its size chosen on the validation starts",
            teacher="AA",
        ),
        Method(
            "AA+DTB:policy-gate",
            "abstract",
            6,
            "tree",
            {"policy_gate_z": 5.0},
            "significant policy gate, Welch z > 5",
        ),
        Method(
            "AA+DTB:policy-gate-z3",
            "abstract",
            6,
            "tree",
            {"policy_gate_z": 3.0},
            "significant policy gate, Welch z > 3",
        ),
        Method(
            "AA+DTB:calibrated",
            "abstract",
            6,
            "tree",
            {"m_o_permutations": 100},
            "M_o from a permutation test of the minimum M (5th percentile)",
        ),
        Method(
            "AA+DTB:merge",
            "abstract",
            6,
            "tree",
            {"merge_siblings": True},
            "literal, plus merging sibling leaves whose greedy actions agree",
        ),
        _value_method(
            "AA+DTB:value",
            "value of split from the leaf's transitions (model based), gain > 1, "
            "share x gain > 0.1, agreeing siblings pruned after training",
        ),
        _value_method(
            "AA+DTB:value-d2",
            "AA+DTB:value with gain > 2 (the validation search's best over two seeds)",
            value_delta=2.0,
        ),
        _value_method(
            "AA+DTB:value-init",
            "AA+DTB:value, children start from the split's estimated action values",
            value_init_children=True,
        ),
        _value_method(
            "AA+DTB:value-lambda",
            "AA+DTB:value learned by Q(lambda), lambda = 0.9 (traces credit the actions that "
            "led into a coarse leaf)",
            learner_options={"trace_decay": 0.9},
        ),
        Method(
            "AA+DTB:value-mc",
            "abstract",
            6,
            "tree",
            {
                "split_rule": "value",
                "value_target": "mc",
                "buffer_size": 20000,
                "n_s": 2000,
                "value_min_records": 5,
            },
            "value of split on Monte Carlo returns (episode-clustered z > 3)",
        ),
        Method(
            "AA+DTB:value-td",
            "abstract",
            6,
            "tree",
            {"split_rule": "value", "value_target": "td", "buffer_size": 5000, "value_delta": 0.5},
            "value of split on one-step TD targets (z > 3, gain > 0.5)",
        ),
        Method(
            "AA+DTB:no-d1",
            "abstract",
            6,
            "tree",
            {"split_dims": (1, 2)},
            "literal, splits on d2 and theta only",
        ),
    )
}
"""Every method ``--methods`` accepts, by name."""

DEFAULT_METHODS = ("CA", "AA", "AA+DTB")


def parse_methods(names: list[str]) -> list[Method]:
    """The methods called ``names``; an unknown name raises ``ValueError`` listing the valid."""
    unknown = [n for n in names if n not in METHODS]
    if unknown:
        raise ValueError(f"unknown method(s) {unknown}; valid: {list(METHODS)}")
    if len(set(names)) != len(names):
        raise ValueError(f"--methods lists a method twice: {names}")
    return [METHODS[n] for n in names]


def make_learner(
    method: Method,
    seed: int,
    learner_params: dict[str, Any],
    grid_params: dict[str, Any],
    tree_params: dict[str, Any],
    tree_overrides: dict[str, Any] | None = None,
) -> QLearner:
    """A fresh learner for ``method`` seeded with ``seed`` (tree: its own seed from it too).

    Tree parameters: the defaults ``tree_params``, then the method's own options, then
    ``tree_overrides`` (the ``--set tree_*`` keys given explicitly). A distilled method has no
    learner of its own before training: this returns its teacher's.
    """
    if method.teacher is not None:
        teacher = METHODS[method.teacher]
        return make_learner(teacher, seed, learner_params, grid_params, tree_params, tree_overrides)
    if method.representation == "grid":
        representation: GridRepresentation | TreeRepresentation = GridRepresentation(**grid_params)
    else:
        representation = TreeRepresentation(
            seed=seed + 7_919, **{**tree_params, **method.tree_options, **(tree_overrides or {})}
        )
    return QLearner(
        representation,
        method.n_actions,
        seed=seed,
        **{**learner_params, **method.learner_options},
    )
