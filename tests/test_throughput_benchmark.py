"""benchmarks/throughput.py: the rows, the alternating MPE2 rounds and the ratio of medians."""

import importlib.machinery
import json
import statistics
import sys
import types

import pytest

from benchmarks import task_throughput, throughput
from herd_marl.envs import herding_v0


@pytest.fixture()
def stand_in_for_mpe2(monkeypatch):
    """MPE2 is an optional extra: a 1-sheep herding_v0 stands in for it, so the comparison's
    bookkeeping is tested everywhere."""
    monkeypatch.setattr(
        throughput,
        "_mpe2_factory",
        lambda: ("simple_tag_v4", lambda: herding_v0.parallel_env(num_sheep=1)),
    )
    monkeypatch.setattr(throughput, "SHEEP", (5, 10))
    monkeypatch.setattr(throughput, "kernel_microseconds", lambda n: {"numpy": 2.0, "numba": 1.0})
    monkeypatch.setattr(throughput, "first_reset_seconds", lambda n: n / 1000.0)
    monkeypatch.setattr(
        throughput, "reset_memory_growth", lambda: dict.fromkeys(throughput.memory_envs(), 0.0)
    )
    # small vector rows, and a 3-sheep vector herding env standing in for VMAS (an extra too)
    monkeypatch.setattr(throughput, "VECTOR_BATCHES", (1, 8))
    monkeypatch.setattr(throughput, "VECTOR_SHEEP", (5,))
    monkeypatch.setattr(throughput, "VECTOR_HERDERS", (1, 2))
    monkeypatch.setattr(throughput, "VECTOR_REFERENCE", (8, 5, 1))
    monkeypatch.setattr(
        throughput, "_vmas_factory", lambda: throughput.herding_vector_factory(3, 1)
    )
    monkeypatch.setattr(task_throughput, "TASK_BATCH", 4)


def test_ratio_is_the_ratio_of_the_medians_of_alternating_rounds(stand_in_for_mpe2, tmp_path):
    result = throughput.run(seconds=0.05, rounds=3)
    keys = {(r["action_type"], r["num_sheep"], r["num_herders"]) for r in result["rows"]}
    assert keys == {
        ("abstract", 5, 1),
        ("abstract", 5, 3),
        ("abstract", 10, 1),
        ("abstract", 10, 3),
        ("continuous", 10, 1),
        ("continuous", 10, 3),
    }
    assert all(r["steps_per_s"] > 0 for r in result["rows"])
    reference = statistics.median(result["reference_steps_per_s_by_round"])
    mpe2 = statistics.median(result["mpe2_steps_per_s_by_round"])
    assert len(result["ratio_by_round"]) == 3
    assert result["ratio_10_sheep_1_herder_abstract_vs_mpe2"] == pytest.approx(reference / mpe2)
    row = next(r for r in result["rows"] if (r["num_sheep"], r["num_herders"]) == (10, 1))
    assert row["steps_per_s"] == reference
    table = throughput.to_markdown(result)
    assert "median rates over 3 alternating rounds" in table
    assert "(each round's own ratio: " in table
    assert f"{result['ratio_10_sheep_1_herder_abstract_vs_mpe2']:.1f}x" in table
    # both workloads are stated beside the ratio
    assert "| MPE2 simple_tag_v4 | discrete |" in table
    assert "herding_v0 (10 sheep, 1 herder, abstract actions) / MPE2 simple_tag_v4 (1 prey" in table
    assert "episodes of at most 400 steps" in table
    for name in throughput.memory_envs():
        assert f"| {name} | 0 |" in table
    assert result["first_reset_s"] == {300: 0.3, 1000: 1.0}
    assert "| 1000 | 1.00 |" in table


def _fake_mpe2(monkeypatch, names):
    """An installed ``mpe2`` package holding env modules ``names`` (recording max_cycles)."""
    package = types.ModuleType("mpe2")
    package.__path__ = []
    package.__spec__ = importlib.machinery.ModuleSpec("mpe2", None, is_package=True)
    monkeypatch.setitem(sys.modules, "mpe2", package)
    calls = []
    for name in names:
        module = types.ModuleType(f"mpe2.{name}")
        module.parallel_env = lambda max_cycles, name=name: calls.append((name, max_cycles))
        monkeypatch.setitem(sys.modules, f"mpe2.{name}", module)
        setattr(package, name, module)
    return calls


@pytest.mark.parametrize(
    "names", [["simple_tag_v4"], ["simple_tag_v3"], ["simple_tag_v3", "simple_tag_v4"]]
)
def test_mpe2_env_is_found_under_either_name_with_herding_episode_length(monkeypatch, names):
    calls = _fake_mpe2(monkeypatch, names)
    name, make = throughput._mpe2_factory()
    assert name == max(names)  # the newest name when both exist
    make()
    assert calls == [(name, throughput.EPISODE_STEPS)]
    assert herding_v0.parallel_env().unwrapped.max_cycles == throughput.EPISODE_STEPS


def test_mpe2_without_a_known_env_fails_loudly(monkeypatch):
    _fake_mpe2(monkeypatch, ["simple_spread_v3"])
    with pytest.raises(ImportError, match="has none of"):
        throughput._mpe2_factory()


def test_cli_writes_results_and_the_docs_table(stand_in_for_mpe2, tmp_path):
    out = tmp_path / "results" / "throughput.json"
    throughput.main(
        ["--seconds", "0.02", "--rounds", "1", "--out", str(out), "--docs", str(tmp_path)]
    )
    assert out.exists() and out.with_suffix(".md").exists()
    assert (tmp_path / "throughput.md").read_text() == out.with_suffix(".md").read_text()
    for png in (out.with_suffix(".png"), tmp_path / "throughput.png"):
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cli_writes_only_its_out_without_docs(stand_in_for_mpe2, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    throughput.main(["--seconds", "0.02", "--rounds", "1", "--out", "run/throughput.json"])
    written = {p.relative_to(tmp_path).as_posix() for p in tmp_path.rglob("*") if p.is_file()}
    assert written == {
        "run/throughput.json",
        "run/throughput.md",
        "run/throughput.png",
        "run/throughput_vector.png",
    }


@pytest.mark.parametrize(("flag", "value"), [("--seconds", "0"), ("--rounds", "0")])
def test_cli_rejects_bad_arguments(flag, value, capsys):
    with pytest.raises(SystemExit):
        throughput.main([flag, value])
    assert flag in capsys.readouterr().err


def test_vector_rows_and_their_ratios_of_medians(stand_in_for_mpe2):
    result = throughput.run(seconds=0.05, rounds=3)
    keys = {(r["num_envs"], r["num_sheep"], r["num_herders"]) for r in result["vector_rows"]}
    assert keys == {(1, 5, 1), (8, 5, 1), (1, 5, 2), (8, 5, 2)}
    assert all(r["steps_per_s"] > 0 for r in result["vector_rows"])
    assert [r["num_envs"] for r in result["vmas_rows"]] == [1, 8]
    assert result["vector_reference"] == {"num_envs": 8, "num_sheep": 5, "num_herders": 1}
    vector = statistics.median(result["vector_steps_per_s_by_round"])
    vmas = statistics.median(result["vmas_steps_per_s_by_round"])
    single = statistics.median(result["reference_steps_per_s_by_round"])
    assert len(result["vector_ratio_vs_vmas_by_round"]) == 3
    assert result["vector_ratio_vs_vmas"] == pytest.approx(vector / vmas)
    assert result["vector_ratio_vs_pettingzoo"] == pytest.approx(vector / single)
    row = next(r for r in result["vector_rows"] if r["num_envs"] == 8 and r["num_herders"] == 1)
    assert row["steps_per_s"] == vector
    table = throughput.to_markdown(result)
    assert "| herding_v0 vector (numba) | 8 | 5 | 1 |" in table
    assert "| VMAS navigation (CPU) | 8 | - | 4 agents |" in table
    assert f"**{result['vector_ratio_vs_vmas']:.1f}x**, random actions" in table
    assert f"**{result['vector_ratio_vs_pettingzoo']:.1f}x**, random actions" in table
    assert "target" not in table
    assert "the ratio of the two sides' median rates over" in table


def test_vector_rows_without_vmas_say_so(stand_in_for_mpe2, monkeypatch):
    monkeypatch.setattr(throughput, "_vmas_factory", lambda: None)
    result = throughput.run(seconds=0.02, rounds=1)
    assert result["vmas_rows"] == [] and result["vector_ratio_vs_vmas"] is None
    assert result["vector_ratio_vs_pettingzoo"] > 0
    assert "VMAS not installed" in throughput.to_markdown(result)


def test_cli_no_vector_and_quick(stand_in_for_mpe2, tmp_path):
    out = tmp_path / "a" / "throughput.json"
    throughput.main(["--seconds", "0.02", "--rounds", "1", "--no-vector", "--out", str(out)])
    result = json.loads(out.read_text())
    assert result["vector_rows"] == [] and result["vmas_rows"] == []
    assert not out.with_name("throughput_vector.png").exists()
    assert "Vector env" not in out.with_suffix(".md").read_text()
    quick = tmp_path / "b" / "throughput.json"
    throughput.main(["--seconds", "0.02", "--rounds", "1", "--quick", "--out", str(quick)])
    result = json.loads(quick.read_text())
    keys = [(r["num_envs"], r["num_sheep"], r["num_herders"]) for r in result["vector_rows"]]
    assert keys == [(b, 10, 1) for b in throughput.QUICK_BATCHES]
    assert result["vector_reference"]["num_envs"] == max(throughput.QUICK_BATCHES)
    png = quick.with_name("throughput_vector.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_follow_up_tasks_rows_are_ratios_of_medians_per_backend(stand_in_for_mpe2):
    """One row per task and backend (pymunk and numba), each the quotient of the median rates
    of alternating rounds, in the table."""
    result = throughput.run(seconds=0.05, rounds=3)
    rows = result["task_rows"]
    assert [(r["env"], r["backend"]) for r in rows] == [
        ("tracking_v0", "pymunk"),
        ("tracking_v0", "numba"),
        ("hunting_v0", "pymunk"),
        ("hunting_v0", "numba"),
    ]
    table = throughput.to_markdown(result)
    for r in rows:
        assert len(r["vector_steps_per_s_by_round"]) == len(r["ratio_by_round"]) == 3
        assert r["ratio"] == pytest.approx(
            statistics.median(r["vector_steps_per_s_by_round"])
            / statistics.median(r["pettingzoo_steps_per_s_by_round"])
        )
        assert f"| {r['env']} | {r['backend']} |" in table
        assert f"**{r['ratio']:.1f}x**" in table
    assert "`<task>.vector_env` at B = 4 against" in table
    assert not throughput.run(seconds=0.05, rounds=1, quick=True)["task_rows"]
