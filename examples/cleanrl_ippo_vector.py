"""IPPO with parameter sharing on the batched vector herding env (CleanRL style).

One network is shared by the M herders of B herding envs that one ``herding_v0.vector_env``
steps per call (the numba backend by default). The trainer is ``policies/ippo_vector.py``, the
PettingZoo trainer's algorithm (``policies/ippo.py``) with the vector env's rollout; the flags
are the same as ``examples/cleanrl_ippo.py`` (one per field of ``Args``), with defaults sized
for a vector env (more envs, shorter rollouts per env), plus ``--backend``.

Usage::

    python examples/cleanrl_ippo_vector.py --num-herders 3 --num-envs 64 --total-timesteps 300000
    python examples/cleanrl_ippo_vector.py --help

A tqdm bar shows env steps, and the outputs are written as the run goes, so an interrupted run
keeps what it did: ``<output-dir>/<run-name>/run.json`` (the arguments, backend and library
versions) before training, a row of ``progress.csv`` after every update, and at the end
``learning_curve.png`` and the wall time in ``run.json``.

Install: ``pip install -e '.[torch]'``.
"""

from __future__ import annotations

import csv
import dataclasses
import importlib.util
import json
import math
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import ModuleType
from typing import Any

from tqdm import tqdm

from herd_marl.extras import missing_extra

try:
    from policies.ippo_vector import (
        BACKENDS,
        Args,
        TrainResult,
        plot_learning_curve,
        train,
        versions,
    )
except ModuleNotFoundError as error:
    raise SystemExit(missing_extra(error, "torch", "examples/cleanrl_ippo_vector.py")) from error

__all__ = ["VECTOR_DEFAULTS", "Run", "main", "parse_args", "run"]

VECTOR_DEFAULTS: dict[str, Any] = {
    "exp_name": "cleanrl_ippo_vector",
    "output_dir": "results/cleanrl_ippo_vector",
    "num_envs": 64,
    "num_steps": 32,
    "total_timesteps": 300_000,
}
"""Defaults that differ from ``examples/cleanrl_ippo.py``: a batch of 64 envs x 32 steps
(2,048 env steps per update where 8 x 128 there are 1,024), so 300,000 env steps are the same
146 updates as its 150,000."""


def _load_cli() -> ModuleType:
    """``examples/cleanrl_ippo.py`` (its flag builder), loaded from this script's folder."""
    path = Path(__file__).with_name("cleanrl_ippo.py")
    spec = importlib.util.spec_from_file_location("_cleanrl_ippo_cli", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


_CLI = _load_cli()


@dataclasses.dataclass(frozen=True)
class Run:
    """A parsed command line: the trainer's arguments and the vector env's backend."""

    args: Args
    backend: str


def parse_args(argv: Sequence[str] | None = None) -> Run:
    """The flags of ``examples/cleanrl_ippo.py`` with :data:`VECTOR_DEFAULTS`, and ``--backend``.

    A value :class:`Args` rejects ends the script with argparse's usage error naming the flag.
    """
    parser = _CLI.build_parser(__doc__.split("\n\n")[0])
    parser.set_defaults(**VECTOR_DEFAULTS)
    parser.add_argument(
        "--backend",
        choices=BACKENDS,
        default="numba",
        help="vector env backend: the compiled batched step, or B pymunk worlds (the reference)",
    )
    values = parser.parse_args(argv)
    return Run(args=_CLI.args_from(values, parser), backend=values.backend)


class _CsvLog:
    """``progress.csv`` written one row at a time (header with the first row), flushed each time."""

    def __init__(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self._handle = path.open("w", newline="")
        self._writer: csv.DictWriter[str] | None = None

    def write(self, row: Mapping[str, float]) -> None:
        if self._writer is None:
            self._writer = csv.DictWriter(self._handle, fieldnames=list(row))
            self._writer.writeheader()
        self._writer.writerow({k: "" if math.isnan(v) else f"{v:.6g}" for k, v in row.items()})
        self._handle.flush()

    def close(self) -> None:
        self._handle.close()


def run(
    args: Args, backend: str = "numba", argv: Sequence[str] = (), progress: bool = True
) -> tuple[TrainResult, Path]:
    """Train, with a tqdm bar and the outputs written as the run goes; return (result, folder).

    ``args.save=False`` writes nothing (the run folder is still named and returned).
    """
    out = Path(args.output_dir) / f"{args.exp_name}__{args.seed}__{int(time.time())}"
    meta: dict[str, Any] = {
        "args": dataclasses.asdict(args),
        "backend": backend,
        "argv": list(argv),
        "versions": versions(),
    }
    log = None
    if args.save:
        out.mkdir(parents=True, exist_ok=True)
        (out / "run.json").write_text(json.dumps(meta, indent=2))
        log = _CsvLog(out / "progress.csv")
    bar = tqdm(
        total=args.num_updates * args.batch_size,
        unit="step",
        desc=f"IPPO, {args.num_envs} envs",
        disable=not progress,
    )

    def on_update(row: dict[str, float]) -> None:
        bar.update(args.batch_size)
        postfix = {"success": f"{row['train_success_rate']:.2f}"}
        if not math.isnan(row["eval_success_rate"]):
            postfix["eval"] = f"{row['eval_success_rate']:.2f}"
        bar.set_postfix(postfix)
        if log is not None:
            log.write(row)

    try:
        result = train(args, on_update=on_update, backend=backend)
    finally:
        bar.close()
        if log is not None:
            log.close()
    if args.save:
        plot_learning_curve(
            out / "learning_curve.png",
            result.history,
            f"IPPO on the vector env ({backend}), M = {args.num_herders}, "
            f"N = {args.num_sheep}, B = {args.num_envs}, seed {args.seed}",
        )
        meta["seconds"] = result.seconds
        meta["env_steps_per_second"] = result.history[-1]["env_steps"] / result.seconds
        (out / "run.json").write_text(json.dumps(meta, indent=2))
    return result, out


def main(argv: Sequence[str] | None = None) -> Path:
    """Train from the command line; return the run folder."""
    parsed = parse_args(argv)
    result, out = run(parsed.args, parsed.backend, list(sys.argv if argv is None else argv))
    last = result.history[-1]
    print(
        f"{int(last['env_steps'])} env steps in {result.seconds:.1f} s; last update: "
        f"success {last['train_success_rate']:.2f}, eval success {last['eval_success_rate']:.2f}",
        flush=True,
    )
    if parsed.args.save:
        print(f"wrote {out}")
    return out


if __name__ == "__main__":
    main()
