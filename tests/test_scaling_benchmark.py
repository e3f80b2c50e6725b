"""benchmarks.scaling: cells, their intervals, the resume after a kill, the outputs."""

import json
import re

import pytest

from benchmarks.outputs import finished_rows
from benchmarks.scaling import NAN_KEYS, evaluate_cell, main, parse_args, to_markdown
from benchmarks.tabular_learners import train_independent
from policies import IndependentLearners, load


def test_a_cell_counts_successes_and_times_with_their_intervals():
    row = evaluate_cell("drive-from-behind", 1, 5, 4, 30_000, 400)
    assert row["episodes"] == 4 and 0.0 <= row["success_rate"] <= 1.0
    low, high = row["success_ci"]
    assert low <= row["success_rate"] <= high
    # drive-from-behind herds five sheep from these starts: times are real and in range
    assert row["success_rate"] == 1.0 and 0.0 < row["time_to_goal_s"] <= 400 * 0.05
    again = evaluate_cell("drive-from-behind", 1, 5, 4, 30_000, 400)
    assert again == row  # the same starts, the same outcome


def test_the_benchmark_resumes_grows_and_refuses_rows_of_other_settings(tmp_path):
    out = tmp_path / "run"
    flags = ["--herders", "1", "--sheep", "5", "--episodes", "2", "--out", str(out)]
    flags += ["--policies", "random", "drive-from-behind"]
    main([*flags, "--docs", str(tmp_path / "docs")])
    lines = (out / "cells.jsonl").read_text().splitlines()
    assert len(lines) == 2
    published = (tmp_path / "docs" / "scaling.md").read_text()
    # the table's Regenerate line names every setting it depends on, the scripted subset too
    command = re.search(r"Regenerate: `python -m benchmarks\.scaling (.*) --docs docs`", published)
    assert command is not None and "--policies random drive-from-behind" in command[1]
    again = parse_args(command[1].split())
    assert to_markdown(finished_rows(out / "cells.jsonl", NAN_KEYS), again) == published
    # a finished cell is read back, not run again (as after a kill): mark one and rerun; a
    # last line cut short by the kill is run again
    marked = json.loads(lines[0])
    marked["success_rate"] = 0.123
    (out / "cells.jsonl").write_text(json.dumps(marked) + "\n" + lines[1][:20])
    main(flags)
    text = (out / "scaling.md").read_text()
    assert "0.12 [" in text and len((out / "cells.jsonl").read_text().splitlines()) == 2
    assert (tmp_path / "docs" / "scaling.png").stat().st_size > 1000
    with pytest.raises(SystemExit, match="other settings"):
        main([*flags, "--max-cycles", "50"])
    # --table-only runs nothing: the new policy's cell is named as still to run
    main([*flags, "strombom", "--table-only"])
    assert len((out / "cells.jsonl").read_text().splitlines()) == 2
    assert (
        "Not run yet (the command below runs them, keeping the rows above): strombom at M = 1, "
        "N = 5." in (out / "scaling.md").read_text()
    )
    main([*flags, "aa-independent", "--table-only", "--learn-herders", "1", "--learn-sheep", "5"])
    assert "(seeds 0 1 2; no cell run yet)" in (out / "scaling.md").read_text()
    # more policies into the same folder: the finished rows are reused, the new one is added
    main([*flags, "strombom"])
    rows = [json.loads(line) for line in (out / "cells.jsonl").read_text().splitlines()]
    assert [r["policy"] for r in rows] == ["random", "drive-from-behind", "strombom"]
    assert (
        "0.12 [" in (out / "scaling.md").read_text()
        and "| strombom |" in (out / "scaling.md").read_text()
    )


def test_bad_arguments_are_refused_before_any_work(tmp_path, capsys):
    with pytest.raises(SystemExit):
        main(["--herders", "0", "--out", str(tmp_path)])
    assert "--herders [0] is not valid" in capsys.readouterr().err


def test_independent_aa_learners_train_and_run_only_in_their_cells(tmp_path):
    out = tmp_path / "run"
    flags = ["--herders", "1", "2", "--sheep", "5", "--episodes", "3", "--out", str(out)]
    flags += ["--policies", "drive-from-behind", "aa-independent", "--learn-herders", "2"]
    flags += ["--learn-sheep", "5", "--learn-seeds", "0", "1", "--learn-trials", "4"]
    main(flags)
    rows = [json.loads(line) for line in (out / "cells.jsonl").read_text().splitlines()]
    learned = [r for r in rows if r["policy"] == "aa-independent"]
    assert [(r["num_herders"], r["num_sheep"]) for r in learned] == [(2, 5)]
    (row,) = learned
    assert row["episodes"] == 2 * 3 and row["seeds"] == [0, 1] and row["trials"] == 4
    assert len(row["seed_success_rates"]) == 2
    assert row["success_rate"] == pytest.approx(sum(row["seed_success_rates"]) / 2)
    assert 4 * 1 <= row["training_env_steps"] <= 4 * 2 * 400  # both seeds' trials, env steps
    text = (out / "scaling.md").read_text()
    assert "| 1 | 5 | " in text and text.split("| 1 | 5 | ")[1].split("\n")[0].endswith("| - |")
    assert "--learn-trials 4" in text
    # the same seeds train the same learners: the row is reproduced exactly
    again = evaluate_cell("aa-independent", 2, 5, 3, 30_000, 400, {"seeds": [0, 1], "trials": 4})
    assert again == {k: v for k, v in row.items() if k != "settings"}
    # each seed's team is saved, and the saved team acts as the trained one
    team = load(out / "policies" / "aa-independent_M2_N5_seed1.npz")
    assert isinstance(team, IndependentLearners) and sorted(team.learners) == [
        "herder_0",
        "herder_1",
    ]
    assert [team.learners[a].visited for a in sorted(team.learners)] == row["visited_states"][1]
    assert row["settings"] == {
        "episodes": 3,
        "seed": 30_000,
        "max_cycles": 400,
        "learn_seeds": [0, 1],
        "learn_trials": 4,
    }


def test_the_cleanrl_ippo_row_trains_on_the_vector_env_and_resumes(tmp_path, monkeypatch):
    pytest.importorskip("torch", reason="extra 'torch' not installed: pip install -e '.[torch]'")
    learn = {"seeds": [3], "deep_steps": 2048}
    row = evaluate_cell("ippo-cleanrl", 2, 5, 2, 30_000, 40, learn, tmp_path)
    assert row["training_env_steps"] == 2048  # two updates of 8 envs x 128 steps
    assert row["episodes"] == 2 and row["seeds"] == [3] and len(row["train_seconds"]) == 1
    saved = json.loads((tmp_path / "deep" / "ippo-cleanrl_M2_N5_seed3.json").read_text())
    assert saved["settings"]["hyperparameters"]["num_envs"] == 8
    assert row["success_rate"] == saved["successes"] / 2

    def refuse(*args, **kwargs):
        raise AssertionError("a finished seed was trained again")

    monkeypatch.setattr("benchmarks.scaling.train_deep", refuse)
    assert evaluate_cell("ippo-cleanrl", 2, 5, 2, 30_000, 40, learn, tmp_path) == row
    with pytest.raises(ValueError, match="needs learn= and folder="):
        evaluate_cell("ippo-cleanrl", 2, 5, 2, 30_000, 40, learn)


def test_deep_flags_are_checked_before_any_work(tmp_path, capsys):
    with pytest.raises(SystemExit):
        main(["--deep-steps", "100", "--out", str(tmp_path)])
    assert "--deep-steps 100 is not valid" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["--deep-herders", "0", "--out", str(tmp_path)])
    assert "--deep-herders [0] is not valid" in capsys.readouterr().err


def test_independent_aa_dtb_learners_grow_trees_as_the_single_herder_method():
    from benchmarks.single_herder.methods import METHODS, make_learner
    from benchmarks.single_herder.settings import Settings
    from policies import TreeRepresentation

    teams, steps = train_independent("aa-dtb-independent", 2, 5, [0, 4], 3, 60)
    assert len(teams) == 2 and 2 * 3 <= steps <= 2 * 3 * 60  # both seeds, 3 trials each
    settings = Settings().to_dict()
    for seed, team in zip([0, 4], teams, strict=True):
        for h, agent in enumerate(sorted(team)):
            learner = team[agent]
            tree = learner.representation
            assert isinstance(tree, TreeRepresentation) and learner.episodes == 3
            fresh = make_learner(
                METHODS["AA+DTB"],
                1_000 * seed + h,
                *(settings[k] for k in ("learner", "grid", "tree")),
            )
            assert tree.params() == fresh.representation.params()  # the benchmark's tree, seeded


@pytest.mark.run_once
def test_each_learned_row_runs_in_the_cells_of_its_own_flags(tmp_path):
    out = tmp_path / "run"
    flags = ["--herders", "1", "2", "--sheep", "5", "10", "--episodes", "1", "--out", str(out)]
    flags += ["--policies", "aa-independent", "aa-dtb-independent", "--learn-seeds", "0"]
    flags += ["--learn-herders", "1", "--learn-sheep", "5", "10", "--learn-trials", "2"]
    flags += ["--tree-herders", "2", "--tree-sheep", "10"]
    main(flags)
    rows = [json.loads(line) for line in (out / "cells.jsonl").read_text().splitlines()]
    cells = {(r["policy"], r["num_herders"], r["num_sheep"]) for r in rows}
    assert cells == {
        ("aa-independent", 1, 5),
        ("aa-independent", 1, 10),
        ("aa-dtb-independent", 2, 10),
    }
    (tree,) = [r for r in rows if r["policy"] == "aa-dtb-independent"]
    assert len(tree["leaves"]) == 1 and len(tree["leaves"][0]) == 2  # one seed, two herders
    assert "leaves" not in rows[0]
    text = (out / "scaling.md").read_text()
    assert "--learn-herders 1 --learn-sheep 5 10 --tree-herders 2 --tree-sheep 10" in text


@pytest.mark.run_once
def test_the_distilled_row_gives_every_herder_a_small_tree_of_its_own_aa(tmp_path, monkeypatch):
    pytest.importorskip(
        "sklearn", reason="distillation needs scikit-learn: pip install -e '.[paper]'"
    )
    import benchmarks.tabular_learners as tabular

    small = {"episodes": 3, "validation_episodes": 2, "dagger_rounds": 1, "sizes": [2, 3]}
    monkeypatch.setattr(tabular, "DISTIL", small)
    learn = {"seeds": [1], "trials": 6}
    row = evaluate_cell("aa-distilled-independent", 2, 5, 2, 30_000, 40, learn, tmp_path)
    (note,) = row["distillation"]
    assert note["size"] in (2, 3) and sorted(note["validation"]) == ["2", "3"]
    (leaves,) = row["leaves"]
    assert len(leaves) == 2 and all(1 <= k <= note["size"] for k in leaves)
    team = load(tmp_path / "policies" / "aa-distilled-independent_M2_N5_seed1.npz")
    assert [team.learners[a].n_states for a in sorted(team.learners)] == leaves
    assert "visited_states" not in row  # fixed trees: never updated


def _rows_by_cell(out):
    rows = finished_rows(out / "cells.jsonl", NAN_KEYS)
    return {(r["policy"], r["num_herders"], r["num_sheep"]): r for r in rows}


def test_cells_in_a_pool_and_on_ray_give_the_rows_of_one_process(tmp_path):
    """The cells are independent: two local processes and Ray tasks on a local cluster give
    every row exactly as one process does (scripted rows and a learned row)."""
    ray = pytest.importorskip("ray", reason="Ray is an optional extra: pip install -e '.[ray]'")
    flags = ["--herders", "1", "--sheep", "5", "6", "--episodes", "3", "--max-cycles", "60"]
    flags += ["--policies", "random", "drive-from-behind", "aa-independent"]
    flags += ["--learn-herders", "1", "--learn-sheep", "5", "--learn-seeds", "0", "1"]
    flags += ["--learn-trials", "4"]
    runs = {"one": [], "pool": ["--workers", "2"], "ray": ["--ray-address", "local"]}
    rows = {}
    for name, extra in runs.items():
        main([*flags, *extra, "--out", str(tmp_path / name)])
        rows[name] = _rows_by_cell(tmp_path / name)
    assert not ray.is_initialized()  # the run left the cluster it started
    assert len(rows["one"]) == 5
    assert rows["pool"] == rows["one"]
    assert rows["ray"] == rows["one"]
