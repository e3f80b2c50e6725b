"""benchmarks.backends at reduced size: the vector backend learns as the pymunk backend does
(every compared quantity's 95% intervals overlap) and the comparison writes its outputs."""

import json
import math

import pytest

from benchmarks.backends import main
from benchmarks.stats import student_ci


def test_student_interval_of_success_rates():
    mean, low, high = student_ci([0.2, 0.4, 0.6])
    assert mean == pytest.approx(0.4)
    # t(0.975, 2) = 4.303, sd = 0.2, n = 3
    assert high - mean == pytest.approx(4.302653 * 0.2 / 3**0.5, rel=1e-6)
    assert low == 0.0  # clipped: a success rate is not negative
    assert all(math.isnan(v) for v in student_ci([1.0])[1:])  # one seed: no interval


@pytest.mark.fidelity
def test_the_backends_agree_at_reduced_size(tmp_path):
    out = tmp_path / "backends"
    args = ["--seeds", "0", "1", "2", "--trials", "150", "--at", "100"]
    args += ["--window", "50", "--eval-episodes", "20", "--out", str(out), "--no-progress"]
    assert main(args) == 0
    result = json.loads((out / "backends.json").read_text())
    rows = result["rows"]
    assert {r["method"] for r in rows} == {"CA", "AA", "AA+DTB"} and len(rows) == 3 * 4
    assert all(len(r["pymunk_seeds"]) == len(r["vector_seeds"]) == 3 for r in rows)
    assert [(r["method"], r["quantity"]) for r in rows if not r["agree"]] == []
    timing = result["timing"]
    assert timing["trials"] == 9 * 150 and timing["vector_training_seconds"] > 0
    assert "python -m benchmarks.backends" in (out / "backends.md").read_text()
    assert (out / "backends.png").stat().st_size > 10_000
    # each run's config records the arguments it was given (its docs' command.txt), not the
    # backends command's
    for backend in ("vector", "pymunk"):
        command = json.loads((out / backend / "config.json").read_text())["command"]
        assert command[0] == "benchmarks.single_herder"
        assert command[-4:] == ["--backend", backend, "--out", str(out / backend)]
