"""BenchMARL's own evaluations, read back from its marl-eval JSON for the scaling table."""

import json

import pytest

from benchmarks.deep_learners import evaluation_returns
from benchmarks.scaling import parse_args, to_markdown


def _marl_eval(out, name, returns):
    folder = out / "benchmarl" / name
    folder.mkdir(parents=True)
    run = {
        f"step_{k}": {"step_count": 4096 * k, "return": [r, r + 0.2]} for k, r in enumerate(returns)
    }
    run["absolute_metrics"] = {"return": [9.0]}
    (folder / f"{name}.json").write_text(
        json.dumps({"herd_marl": {"herding": {"ippo": {"seed_0": run}}}})
    )
    return {"benchmarl_folder": f"benchmarl/{name}"}


def test_the_returns_are_read_in_the_order_of_the_evaluations(tmp_path):
    returns = [0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 4.5, 5.0, 5.5]  # step_10 sorts after step_9
    saved = _marl_eval(tmp_path, "ippo_run", returns)
    assert evaluation_returns(tmp_path, saved) == pytest.approx([r + 0.1 for r in returns])
    assert evaluation_returns(tmp_path, {"env_steps": 1}) == []  # a CleanRL seed: none
    assert evaluation_returns(tmp_path, {"benchmarl_folder": "benchmarl/gone"}) == []


def test_the_table_names_each_seeds_last_evaluation(tmp_path):
    deep = tmp_path / "deep"
    deep.mkdir()
    for seed, last in ((0, 3.8), (1, 1.9)):
        saved = _marl_eval(tmp_path, f"ippo_{seed}", [0.4, last - 0.1])
        (deep / f"ippo-benchmarl_M5_N30_seed{seed}.json").write_text(json.dumps(saved))
    args = parse_args(["--herders", "5", "--sheep", "30", "--out", str(tmp_path)])
    args.policies = ["ippo-benchmarl"]
    row = {
        "policy": "ippo-benchmarl",
        "num_herders": 5,
        "num_sheep": 30,
        "episodes": 100,
        "success_rate": 0.8,
        "success_ci": [0.7, 0.9],
        "time_to_goal_s": 6.5,
        "time_ci": [6.0, 7.0],
        "seeds": [0, 1],
        "training_env_steps": 2 * 196_608,
        "seed_success_rates": [1.0, 0.6],
    }
    text = to_markdown([row], args)
    assert "last of 2 over the run" in text and "M = 5, N = 30: 3.8 1.9." in text
