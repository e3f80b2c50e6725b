"""The README's sentences about the scaling study say what docs/scaling.md says, and its
single-herder timing what the run's timing.json says.

Every number a sentence states is read here from the committed table it cites, and so is every
comparison the sentence makes: "beats" and "loses" mean disjoint 95% intervals against the best
scripted row of the cell, "ties" overlapping ones. The list of cells where learning loses is
computed from the table and must be exactly the list the README states, so a republished table
that moves a cell fails here until the README says so.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import pytest

from benchmarks.scaling_figure import read_table

ROOT = Path(__file__).resolve().parents[1]
README = " ".join((ROOT / "README.md").read_text().split())
"""The README with its line breaks folded, so a sentence is found across wrapped lines."""
SCRIPTED = ("drive-from-behind", "strombom")
"""The scripted rows a learned row is compared with (random is not a baseline to beat)."""
DEEP = ("ippo-benchmarl", "mappo-benchmarl", "ippo-cleanrl")


@dataclass(frozen=True)
class Entry:
    """One cell of the table: success rate, its 95% interval, mean time to goal (s) or None."""

    rate: float
    low: float
    high: float
    seconds: float | None

    def text(self) -> str:
        return f"{self.rate:.2f}"

    def interval(self) -> str:
        return f"{self.rate:.2f} [{self.low:.2f}, {self.high:.2f}]"


def read_entries(path: Path) -> dict[tuple[str, int, int], Entry]:
    """Every (policy, M, N) entry of the scaling page's tables ("-", not run, left out), read
    by the study's own table reader."""
    rows, _ = read_table(path)
    return {
        (r["policy"], r["num_herders"], r["num_sheep"]): Entry(
            r["success_rate"],
            *r["success_ci"],
            None if math.isnan(r["time_to_goal_s"]) else r["time_to_goal_s"],
        )
        for r in rows
    }


TABLE = read_entries(ROOT / "docs" / "scaling.md")


def best_scripted(m: int, n: int) -> Entry:
    return max((TABLE[(p, m, n)] for p in SCRIPTED), key=lambda e: e.rate)


def verdict(policy: str, m: int, n: int) -> str:
    """ "win", "loss" or "tie" of a learned row against the cell's best scripted row."""
    own, best = TABLE[(policy, m, n)], best_scripted(m, n)
    if own.low > best.high:
        return "win"
    if own.high < best.low:
        return "loss"
    return "tie"


LEARNED = sorted({p for p, _, _ in TABLE if p not in SCRIPTED and p != "random" and "@" not in p})


def said(sentence: str) -> None:
    assert sentence in README, f"the README does not say: {sentence!r}"


def span(values: list[float]) -> str:
    return f"{min(values):.2f} to {max(values):.2f}"


def test_the_table_is_read_whole():
    cells = {(m, n) for _, m, n in TABLE}
    assert cells == {(m, n) for m in (1, 2, 3, 5) for n in (5, 10, 30, 100)}
    assert set(LEARNED) == {
        "aa-independent",
        "aa-dtb-independent",
        "aa-distilled-independent",
        *DEEP,
    }
    assert TABLE[("drive-from-behind@vector", 5, 100)].rate == 0.80


def test_where_learning_wins():
    aa, ippo, cleanrl, dfb = (
        TABLE[(p, 1, 30)]
        for p in ("aa-independent", "ippo-benchmarl", "ippo-cleanrl", "drive-from-behind")
    )
    assert best_scripted(1, 30) == dfb
    for policy in ("aa-independent", "ippo-benchmarl", "ippo-cleanrl"):
        assert verdict(policy, 1, 30) == "win"
    said(
        f"One herder, 30 sheep: AA (a Q-learner per herder) succeeds in {aa.text()}, BenchMARL's "
        f"IPPO in {ippo.text()}, the CleanRL IPPO in {cleanrl.text()}, drive-from-behind in "
        f"{dfb.text()}."
    )
    for policy, herders in (("aa-independent", (1, 2, 3)), ("ippo-benchmarl", (1, 2, 3, 5))):
        assert all(verdict(policy, m, 100) == "win" for m in herders), policy
    aa100 = [TABLE[("aa-independent", m, 100)].text() for m in (1, 2, 3)]
    ippo100 = [TABLE[("ippo-benchmarl", m, 100)].text() for m in (1, 2, 3, 5)]
    best100 = [best_scripted(m, 100).text() for m in (1, 2, 3, 5)]
    said(
        f"100 sheep: AA gets {aa100[0]}, {aa100[1]} and {aa100[2]} with one, two and three "
        f"herders, BenchMARL's IPPO {ippo100[0]}, {ippo100[1]}, {ippo100[2]} and, with five, "
        f"{ippo100[3]}, the best scripted rule {best100[0]}, {best100[1]}, {best100[2]} and "
        f"{best100[3]}."
    )
    two, dfb2 = TABLE[("ippo-benchmarl", 2, 30)], TABLE[("drive-from-behind", 2, 30)]
    assert verdict("ippo-benchmarl", 2, 30) == "tie" and two.rate == dfb2.rate
    assert two.seconds is not None and dfb2.seconds is not None and two.seconds < dfb2.seconds
    said(
        f"Two herders, 30 sheep: IPPO ties drive-from-behind ({two.text()}), sooner "
        f"({two.seconds} s against {dfb2.seconds} s)"
    )


STATED_LOSSES = {
    *(("ippo-benchmarl", 5, n) for n in (5, 30)),
    *(("mappo-benchmarl", 5, n) for n in (5, 30, 100)),
    *(("ippo-cleanrl", 5, n) for n in (5, 10, 30)),
    ("mappo-benchmarl", 1, 5),
    ("ippo-cleanrl", 3, 5),
}
"""The deep rows' losses the README names, each checked against its sentence below."""


def test_the_deep_rows_losses_are_exactly_the_stated_ones():
    losses = {(p, m, n) for p, m, n in TABLE if p in DEEP and verdict(p, m, n) == "loss"}
    assert losses == STATED_LOSSES
    for n, rows in ((5, "0.98"), (30, "1.00")):
        rates = [TABLE[(p, 5, n)].rate for p in DEEP]
        assert best_scripted(5, n).text() == rows
        said(f"{span(rates)} against {rows}")
    said(
        "with five herders and 5 or 30 sheep every deep row loses beyond the intervals "
        f"({span([TABLE[(p, 5, 5)].rate for p in DEEP])} against {best_scripted(5, 5).text()}; "
        f"{span([TABLE[(p, 5, 30)].rate for p in DEEP])} against {best_scripted(5, 30).text()})"
    )
    for policy, name, m, n, herders in (
        ("mappo-benchmarl", "MAPPO", 5, 100, "five herders"),
        ("ippo-cleanrl", "the CleanRL IPPO", 5, 10, "five herders"),
    ):
        own, best = TABLE[(policy, m, n)], best_scripted(m, n)
        said(f"{name} with {herders} and {n} sheep ({own.text()} against {best.text()})")
    for policy, name, m, herders in (
        ("mappo-benchmarl", "MAPPO", 1, "one herder"),
        ("ippo-cleanrl", "the CleanRL IPPO", 3, "three herders"),
    ):
        own, best = TABLE[(policy, m, 5)], best_scripted(m, 5)
        said(f"{name} with {herders} and 5 sheep ({own.text()} against {best.text()}; seeds")


def test_the_ties_and_the_tabular_rows():
    small = [(m, n) for m in (1, 2, 3) for n in (5, 10)]
    assert all(verdict("ippo-benchmarl", m, n) == "tie" for m, n in small)
    said(
        "With 5 or 10 sheep and one to three herders BenchMARL's IPPO ties drive-from-behind "
        f"({span([TABLE[('ippo-benchmarl', m, n)].rate for m, n in small])})"
    )
    for policy in ("aa-independent", "aa-distilled-independent"):
        ran = [(m, n) for m, n in small if (policy, m, n) in TABLE]
        assert ran and all(verdict(policy, m, n) == "tie" for m, n in ran), policy
        assert any(TABLE[(policy, m, n)].rate < best_scripted(m, n).rate for m, n in ran)
    said("AA and the distilled trees trail it within the intervals")
    aa, dfb = TABLE[("aa-independent", 1, 5)], TABLE[("drive-from-behind", 1, 5)]
    said(f"one herder's AA is slower too ({aa.seconds} s against {dfb.seconds} s, five sheep)")
    trees = [key for key in TABLE if key[0] == "aa-dtb-independent"]
    lost = [key for key in trees if verdict(*key) == "loss"]
    words = {7: "seven", 9: "nine"}
    said(
        f"The literal AA+DTB trees lose beyond the intervals in {words[len(lost)]} of "
        f"{words[len(trees)]} cells ({span([TABLE[key].rate for key in lost])})"
    )
    distilled = [key for key in TABLE if key[0] == "aa-distilled-independent"]
    assert not any(verdict(*key) == "loss" for key in distilled)
    said(f"does not ({span([TABLE[key].rate for key in distilled])})")


def test_the_backends_part_where_bodies_crowd():
    """The dense-flock sentence is docs/vector_fidelity.md's M = 5, N = 100 success rows."""
    lines = (ROOT / "docs" / "vector_fidelity.md").read_text().splitlines()
    dense = [line for line in lines if "M = 5, N = 100" in line and "): success |" in line]
    (default,) = [line for line in dense if "default solvers" in line]
    (swept,) = [line for line in dense if "solver_iterations = 100" in line]
    numba, pymunk = (float(cell.split()[0]) for cell in default.split("|")[2:4])
    swept_numba = float(swept.split("|")[2].split()[0])
    assert "(CIs DO NOT overlap)" in default and "(CIs overlap)" in swept
    starts = re.search(r"constrained starts \((\d+);", default)
    assert starts
    said(
        f"with five herders and 100 sheep drive-from-behind succeeds {numba:.3f} on numba and "
        f"{pymunk:.3f} on pymunk ({starts.group(1)} starts, intervals disjoint)"
    )
    said(f"with `solver_iterations=100` numba gives {swept_numba:.3f} too")


def test_the_vector_commands_time_is_its_timing_file():
    import json

    timing = json.loads((ROOT / "docs" / "single_herder_vector" / "timing.json").read_text())
    assert timing["backend"] == "vector"
    parts = ("lockstep_training_seconds", "jobs_seconds", "outputs_seconds")
    assert timing["total_seconds"] == pytest.approx(sum(timing[k] for k in parts))
    train, jobs, outputs = (timing[k] for k in parts)
    said(
        f"The whole command took {timing['total_seconds']:.1f} s here: {train:.1f} s of training "
        f"(worker start and cached kernels included), {jobs:.1f} s of greedy evaluation of the 15 "
        f"policies on the pymunk env and {outputs:.1f} s of summary, figures and GIFs"
    )
    command = (ROOT / "docs" / "single_herder_vector" / "command.txt").read_text()
    assert "--backend vector" in command and "--seeds 0 1 2 3 4" in command
    summary = json.loads((ROOT / "docs" / "single_herder_vector" / "summary.json").read_text())
    assert len(summary["methods"]) * 5 == 15


def test_the_single_herder_headlines_are_the_published_summary():
    import json

    methods = json.loads((ROOT / "docs" / "single_herder" / "summary.json").read_text())["methods"]
    aa, ca = (methods[m]["training_success_at_2000"]["mean"] for m in ("AA", "CA"))
    assert aa > ca
    said(f"is {aa:.2f} for AA and {ca:.2f} for CA (5 seeds;")
    assert all(len(methods[m]["seeds"]) == 5 for m in ("AA", "CA"))
    leaves = methods["AA:distilled"]["leaves"]
    held = [
        methods["AA:distilled"][f"greedy_held_out_{k}"]["mean"]
        for k in ("constrained", "unconstrained")
    ]
    grid = methods["AA"]["greedy_held_out_unconstrained"]["mean"]
    assert held[1] > grid
    said(
        f"(`AA:distilled`, {leaves['mean']:.0f} [{leaves['min']:.0f}, {leaves['max']:.0f}] leaves)"
        f" succeeds on {held[0]:.2f} of the held-out constrained starts and {held[1]:.2f} of the "
        f"unconstrained ones, where AA's grid gets {grid:.2f}"
    )


def test_the_backends_ratio_is_the_quotient_of_its_times():
    text = " ".join((ROOT / "docs" / "backends.md").read_text().split())
    match = re.search(r"vector ([\d.]+) s \(wall\), pymunk ([\d.]+) s .*?, ([\d.]+)x", text)
    assert match, "the training-time line of docs/backends.md"
    vector, pymunk, ratio = (float(g) for g in match.groups())
    assert round(pymunk / vector, 1) == ratio
    said(f"took {vector} s on the vector env and {pymunk} s on the pymunk env, {ratio}x")
    overlap = re.search(r"(\d+) of (\d+) quantities overlap", text)
    assert overlap and overlap.group(1) == overlap.group(2)
    said(f"{overlap.group(1)} of {overlap.group(2)} quantities")


def test_the_seeded_starts_verdict_is_its_before_after_page():
    lines = (ROOT / "docs" / "seeded_starts.md").read_text().splitlines()
    text = " ".join(lines)
    verdict = re.search(r"(\d+) of (\d+) quantities have overlapping intervals", text)
    assert verdict and verdict.group(1) == verdict.group(2)
    rows = [line for line in lines if line.endswith(("| yes |", "| **no** |"))]
    assert len(rows) == int(verdict.group(2)) and all(r.endswith("| yes |") for r in rows)
    said(f"{verdict.group(1)} of {verdict.group(2)} overlapping their earlier intervals")
