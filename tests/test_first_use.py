"""benchmarks.first_use: the README's snippets timed in fresh processes with a cold, then a
warm numba cache."""

from __future__ import annotations

import statistics
from pathlib import Path

import pytest

from benchmarks import first_use

ROOT = Path(__file__).resolve().parents[1]


def test_the_timed_snippets_are_the_readmes():
    readme = (ROOT / "README.md").read_text()
    blocks = [part.split("```", 1)[0] for part in readme.split("```python\n")[1:]]
    snippets = [code for name, code in first_use.SNIPPETS.items() if name != "import herd_marl"]
    assert snippets == blocks


def test_each_snippet_gets_a_cache_of_its_own_kept_for_its_warm_rounds(monkeypatch):
    code = (
        "import os, pathlib\n"
        "cache = pathlib.Path(os.environ['NUMBA_CACHE_DIR'])\n"
        "assert cache.name.startswith('herd_marl_first_use_') and cache.is_dir()\n"
        "runs = cache / 'runs'\n"
        "runs.write_text(runs.read_text() + 'x' if runs.exists() else 'x')\n"
        "assert len(runs.read_text()) <= 3  # one cold and two warm runs, no other snippet's\n"
    )
    monkeypatch.setattr(first_use, "SNIPPETS", {"a": code, "b": code})
    result = first_use.run(warm_rounds=2, progress=False)
    assert [r["snippet"] for r in result["rows"]] == ["a", "b"]
    for row in result["rows"]:
        assert row["cold_s"] > 0 and len(row["warm_s_by_round"]) == 2
        assert row["warm_s"] == statistics.median(row["warm_s_by_round"])
    table = first_use.to_markdown(result)
    assert "| a | " in table and "median of 2 runs" in table


def test_a_failing_snippet_is_reported_with_its_error(tmp_path):
    with pytest.raises(RuntimeError, match="ZeroDivisionError"):
        first_use.time_process("1 / 0", tmp_path)


def test_bad_arguments_are_refused_before_any_work(tmp_path, capsys):
    with pytest.raises(SystemExit):
        first_use.main(["--warm-rounds", "0"])
    assert "--warm-rounds 0 is invalid" in capsys.readouterr().err
    folder = tmp_path / "x.json"
    folder.mkdir()
    with pytest.raises(SystemExit):
        first_use.main(["--out", str(folder)])
    assert "is a folder" in capsys.readouterr().err
