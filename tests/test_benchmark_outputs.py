"""A benchmark run writes only into its ``--out``; publishing into docs/ takes ``--docs DIR``.

The committed docs/ files are what the README shows, so a quick run with a small budget must
never overwrite them. Each test runs from an empty working directory and lists every file the
run created (benchmarks.throughput: tests/test_throughput_benchmark.py). The rows a killed run
left in its JSON-lines file are read back by ``benchmarks.outputs.finished_rows``.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time
from pathlib import Path

import pytest

from benchmarks import multi_herder, tasks, throughput
from benchmarks.outputs import SummedSeconds, append_row, finished_rows


def _files(root: Path) -> set[str]:
    return {p.relative_to(root).as_posix() for p in root.rglob("*") if p.is_file()}


@pytest.fixture()
def tiny_tasks(monkeypatch):
    """The tasks benchmark with one team size and 20-step episodes (the files are the same)."""
    monkeypatch.setattr(tasks, "TEAM_SIZES", (1,))
    monkeypatch.setattr(tasks, "MAX_CYCLES", 20)


def test_tasks_writes_only_its_out(tiny_tasks, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    tasks.main(["--episodes", "2", "--out", "run"])
    assert _files(tmp_path) == {
        "run/cells.jsonl",
        "run/episodes.json",
        "run/summary.json",
        "run/tasks.md",
        "run/tasks.png",
    }


def test_tasks_resumes_after_its_last_cell_and_runs_the_same_in_a_pool(tiny_tasks, tmp_path):
    """A cell cut short by a kill runs again, the finished ones are kept (not rerun), and two
    local processes give every record of one; another --episodes into the folder is refused."""
    straight, resumed, pooled = tmp_path / "straight", tmp_path / "resumed", tmp_path / "pool"
    tasks.main(["--episodes", "2", "--out", str(straight)])
    lines = (straight / "cells.jsonl").read_text().splitlines()
    assert len(lines) == 2 * len(tasks.POLICIES)  # tracking and hunting, one team size
    marked = json.loads(lines[0])
    marked["records"][0]["steps"] = -1  # a finished cell is read back, not run again
    resumed.mkdir()
    (resumed / "cells.jsonl").write_text(json.dumps(marked) + "\n" + lines[1][:30])
    tasks.main(["--episodes", "2", "--out", str(resumed)])
    records = json.loads((resumed / "episodes.json").read_text())
    expected = json.loads((straight / "episodes.json").read_text())
    assert records[0]["steps"] == -1 and records[1:] == expected[1:]
    tasks.main(["--episodes", "2", "--workers", "2", "--out", str(pooled)])
    assert (pooled / "episodes.json").read_text() == (straight / "episodes.json").read_text()
    with pytest.raises(SystemExit, match="with 2 episodes, not 3"):
        tasks.main(["--episodes", "3", "--out", str(straight)])


def test_tasks_publishes_with_docs(tiny_tasks, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    tasks.main(["--episodes", "2", "--out", "run", "--docs", "published"])
    assert {f for f in _files(tmp_path) if f.startswith("published/")} == {
        "published/tasks.md",
        "published/tasks.png",
    }
    assert Path("published/tasks.md").read_text() == Path("run/tasks.md").read_text()


def test_multi_herder_publishes_only_when_asked():
    """The run itself needs torch (tests/test_multi_herder_benchmark.py runs it with and
    without ``--docs``); the flag has no default."""
    assert multi_herder.parse_args([]).docs is None
    assert multi_herder.parse_args(["--docs", "docs"]).docs == Path("docs")


@pytest.mark.parametrize(
    ("run", "flags", "message"),
    [
        (tasks.main, ["--out", "taken"], "--out taken is not usable: taken is a file"),
        (tasks.main, ["--docs", "taken/docs"], "--docs taken/docs is not usable: taken is a file"),
        (multi_herder.parse_args, ["--out", "taken"], "--out taken is not usable: taken is a file"),
        (throughput.main, ["--out", "."], "--out . is not usable: . is a folder"),
        (throughput.main, ["--docs", "taken"], "--docs taken is not usable: taken is a file"),
    ],
    ids=["tasks-out", "tasks-docs", "multi-herder-out", "throughput-out", "throughput-docs"],
)
def test_unusable_output_paths_are_refused_before_any_work(
    run, flags, message, tmp_path, monkeypatch, capsys
):
    monkeypatch.chdir(tmp_path)
    Path("taken").write_text("a file")
    with pytest.raises(SystemExit) as exit_info:
        run(flags)
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["taken"]


def test_finished_rows_drop_only_a_last_line_cut_short(tmp_path):
    path = tmp_path / "cells.jsonl"
    assert finished_rows(path) == []
    path.write_text('{"a": 1}\n\n{"a": 2}\n{"a": 3, "b"')
    assert finished_rows(path) == [{"a": 1}, {"a": 2}]
    assert path.read_text() == '{"a": 1}\n{"a": 2}\n'  # the cut line is gone from the file
    path.write_text('{"a": 1}\n{"a": \n{"a": 3}\n')
    with pytest.raises(json.JSONDecodeError):
        finished_rows(path)  # damage before the last line is not a kill: it is refused


_SLEEPER = """
import sys, time
from pathlib import Path
from benchmarks.outputs import SummedSeconds
with SummedSeconds(Path(sys.argv[1]), "seconds", {"kind": "test"}, every=0.2):
    print("started", flush=True)
    time.sleep(60)
"""


def test_summed_seconds_keep_a_killed_invocations_time(tmp_path):
    """SIGKILL three seconds into an invocation: the file still holds about three seconds
    (one tick lost at most), and the next invocation adds its own to them."""
    path = tmp_path / "timing.json"
    path.write_text(json.dumps({"kind": "test", "seconds": 10.0, "other": 1}))
    process = subprocess.Popen(
        [sys.executable, "-c", _SLEEPER, str(path)],
        cwd=Path(__file__).resolve().parents[1],
        stdout=subprocess.PIPE,
        text=True,
    )
    assert process.stdout is not None and process.stdout.readline() == "started\n"
    time.sleep(3.0)
    process.kill()
    process.wait()
    killed = json.loads(path.read_text())
    assert killed["other"] == 1 and killed["kind"] == "test"
    assert 10.0 + 3.0 - 0.2 - 0.5 <= killed["seconds"] <= 10.0 + 3.0 + 0.5
    with SummedSeconds(path, "seconds", {"kind": "test"}) as clock:
        time.sleep(0.1)
    assert clock.seconds >= 0.1
    assert clock.total == killed["seconds"] + clock.seconds
    assert json.loads(path.read_text())["seconds"] == clock.total
    assert not list(tmp_path.glob("*.tmp"))


def test_rows_are_strict_json_and_their_nans_come_back(tmp_path):
    """A row without a time to the goal is written as strict JSON (``null``, never a bare
    ``NaN``) and read back with its NaNs where the reader names them; other nulls stay None."""
    path = tmp_path / "cells.jsonl"
    row = {
        "time_to_goal_s": math.nan,
        "time_ci": [math.nan, math.inf],
        "settings": {"deep_steps": None},
        "variants": [{"time_to_goal_s": math.nan, "success_rate": 0.5}],
    }
    with path.open("a") as f:
        append_row(f, row)
        append_row(f, {"time_to_goal_s": 6.5, "time_ci": [6.0, 7.0]})

    def strict(constant: str) -> None:
        raise AssertionError(f"non-standard JSON constant {constant}")

    lines = path.read_text().splitlines()
    parsed = [json.loads(line, parse_constant=strict) for line in lines]
    assert parsed[0]["time_ci"] == [None, None] and len(parsed) == 2
    back, second = finished_rows(path, ("time_to_goal_s", "time_ci"))
    assert math.isnan(back["time_to_goal_s"]) and all(map(math.isnan, back["time_ci"]))
    assert math.isnan(back["variants"][0]["time_to_goal_s"])
    assert back["settings"] == {"deep_steps": None}
    assert second == {"time_to_goal_s": 6.5, "time_ci": [6.0, 7.0]}
    assert finished_rows(path)[0]["time_to_goal_s"] is None  # no keys named: nulls as written
