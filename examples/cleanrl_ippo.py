"""IPPO with parameter sharing on multi-herder herding_v0 (CleanRL style): the command line.

The trainer is one readable file, ``policies/ippo.py`` (the shared actor-critic, the rollout
loop, GAE, the clipped PPO update, evaluation on fixed starts); this script turns every field of
its ``Args`` dataclass into a flag, trains, prints one line per update and writes the outputs.

Usage::

    python examples/cleanrl_ippo.py --num-herders 3 --total-timesteps 150000
    python examples/cleanrl_ippo.py --help

Writes ``<output-dir>/<run-name>/progress.csv`` (one row per update), ``learning_curve.png`` and
``run.json`` (the arguments, seed and library versions needed to reproduce the run).

Install: ``pip install -e '.[torch]'``.
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import inspect
import itertools
import json
import math
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from herd_marl.extras import missing_extra

try:
    from policies.ippo import (
        Agent,
        Args,
        ArgsError,
        Evaluation,
        TrainResult,
        agent_policy,
        evaluate,
        plot_learning_curve,
        train,
        versions,
        write_csv,
    )
except ModuleNotFoundError as error:
    raise SystemExit(missing_extra(error, "torch", "examples/cleanrl_ippo.py")) from error

__all__ = [
    "Agent",
    "Args",
    "ArgsError",
    "Evaluation",
    "TrainResult",
    "agent_policy",
    "args_from",
    "build_parser",
    "evaluate",
    "field_docs",
    "main",
    "parse_args",
    "train",
]


def field_docs(cls: type) -> dict[str, str]:
    """The docstring under each field of dataclass ``cls`` (the string literal after it)."""
    tree = ast.parse(inspect.getsource(cls))
    body = tree.body[0].body  # type: ignore[attr-defined]
    docs: dict[str, str] = {}
    for node, following in itertools.pairwise(body):
        if (
            isinstance(node, ast.AnnAssign)
            and isinstance(node.target, ast.Name)
            and isinstance(following, ast.Expr)
            and isinstance(following.value, ast.Constant)
            and isinstance(following.value.value, str)
        ):
            docs[node.target.id] = following.value.value
    return docs


def _parse_bool(text: str) -> bool:
    lowered = text.lower()
    if lowered in ("1", "true", "yes", "on"):
        return True
    if lowered in ("0", "false", "no", "off"):
        return False
    raise argparse.ArgumentTypeError(f"expected true or false, got {text!r}")


def _parse_optional_float(text: str) -> float | None:
    return None if text.lower() == "none" else float(text)


def build_parser(description: str | None = None) -> argparse.ArgumentParser:
    """The parser of :class:`Args`: one ``--flag`` per field, help from the field docstrings."""
    parser = argparse.ArgumentParser(
        description=description or __doc__.split("\n\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    docs = field_docs(Args)
    hints = {f.name: str(f.type) for f in dataclasses.fields(Args)}
    converters: dict[str, Callable[[str], Any]] = {
        "int": int,
        "float": float,
        "str": str,
        "bool": _parse_bool,
        "float | None": _parse_optional_float,
    }
    for f in dataclasses.fields(Args):
        parser.add_argument(
            "--" + f.name.replace("_", "-"),
            type=converters[hints[f.name]],
            default=f.default,
            help=docs.get(f.name, ""),
            metavar=hints[f.name].split(" ")[0].upper(),
        )
    return parser


def args_from(values: argparse.Namespace, parser: argparse.ArgumentParser) -> Args:
    """:class:`Args` from the parsed flags (other flags of ``parser`` are ignored); a value
    :class:`Args` rejects ends the script with ``parser``'s usage error naming the flag."""
    fields = {f.name for f in dataclasses.fields(Args)}
    try:
        return Args(**{k: v for k, v in vars(values).items() if k in fields})
    except ArgsError as error:
        parser.error(f"--{error.field.replace('_', '-')}: {error}")


def parse_args(argv: Sequence[str] | None = None) -> Args:
    """Build :class:`Args` from the command line: one ``--flag`` per field, help from docstrings.

    A value :class:`Args` rejects (``--num-envs 0``, ``--total-timesteps 0``, ...) ends the
    script with argparse's usage error naming the flag, before anything is trained.
    """
    parser = build_parser()
    return args_from(parser.parse_args(argv), parser)


def main(argv: Sequence[str] | None = None) -> Path:
    """Train from the command line; print a line per update; return the run folder."""
    args = parse_args(argv)
    run_name = f"{args.exp_name}__{args.seed}__{int(time.time())}"
    result = train(args, on_update=lambda row: print(_format_row(row), flush=True))
    out = Path(args.output_dir) / run_name
    if args.save:
        write_csv(out / "progress.csv", result.history)
        plot_learning_curve(
            out / "learning_curve.png",
            result.history,
            f"IPPO, M = {args.num_herders}, N = {args.num_sheep}, seed {args.seed}",
        )
        (out / "run.json").write_text(
            json.dumps(
                {
                    "args": dataclasses.asdict(args),
                    "argv": list(sys.argv if argv is None else argv),
                    "versions": versions(),
                    "seconds": result.seconds,
                },
                indent=2,
            )
        )
        print(f"wrote {out}")
    return out


def _format_row(row: Mapping[str, float]) -> str:
    text = (
        f"update {int(row['update'])} steps {int(row['env_steps'])}: "
        f"episodes {int(row['episodes'])} success {row['train_success_rate']:.2f} "
        f"return {row['train_return']:.1f} pg {row['policy_loss']:.3f} "
        f"v {row['value_loss']:.3f}"
    )
    if not math.isnan(row["eval_success_rate"]):
        text += (
            f" | eval success {row['eval_success_rate']:.2f} "
            f"time-to-goal {row['eval_time_to_goal_s']:.1f} s"
        )
    return text


if __name__ == "__main__":
    main()
