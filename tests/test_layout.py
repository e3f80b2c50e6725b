"""herd_marl.tasks.layout: a vector's columns declared once, and herding's kernels writing the
columns its layout names."""

from __future__ import annotations

import math

import numpy as np
import pytest

from herd_marl.envs import herding_v0
from herd_marl.tasks.herding import FEATURES, OBSERVATION, STATE
from herd_marl.tasks.layout import Block, Layout, Record, evaluate

PAIR = Layout(
    (
        Block("own", "own x, y (m)", "-R", "R", width=2),
        Block("speed", "speed (m/s)", "0", "2 * V"),
        Block("others", "others x, y (m)", "-D", "D", width=2, repeat="M - 1"),
        Block("flag", "a flag", "0", "1"),
    )
)


def test_evaluate_reads_arithmetic_over_symbols_and_refuses_the_rest():
    assert evaluate("-R", {"R": 3.5}) == -3.5
    assert evaluate("2 * V + 1", {"V": 1.5}) == 4.0
    assert evaluate("-pi", {}) == -math.pi
    with pytest.raises(ValueError, match="uses 'Q', which has no value"):
        evaluate("Q", {"R": 1.0})
    with pytest.raises(ValueError, match="expected arithmetic"):
        evaluate("__import__('os')", {})
    with pytest.raises(ValueError, match="expected arithmetic"):
        evaluate("R ** 2", {"R": 2.0})


def test_resolve_gives_bounds_sizes_and_the_column_of_every_block():
    columns = PAIR.resolve({"R": 3.5, "D": 7.0, "V": 1.5, "M": 3})
    assert columns.size == 2 + 1 + 4 + 1
    assert columns.low.tolist() == [-3.5, -3.5, 0.0, -7.0, -7.0, -7.0, -7.0, 0.0]
    assert columns.high.tolist() == [3.5, 3.5, 3.0, 7.0, 7.0, 7.0, 7.0, 1.0]
    assert columns.start("flag") == 7 and columns.slice("others") == slice(3, 7)
    box = columns.box()
    assert box.dtype == np.float32 and box.shape == (8,)
    # one agent: the repeated block is empty, the next one moves up
    assert PAIR.resolve({"R": 1.0, "D": 2.0, "V": 1.0, "M": 1}).start("flag") == 3


def test_fixed_columns_stop_at_the_first_block_of_variable_length():
    assert PAIR.fixed_start("speed") == 2 and PAIR.fixed_start("others") == 3
    with pytest.raises(ValueError, match="follows 'others', whose length varies"):
        PAIR.fixed_start("flag")
    with pytest.raises(KeyError, match="no block 'nope'"):
        PAIR.fixed_start("nope")


def test_a_layout_refuses_repeated_names_and_bad_repeats():
    with pytest.raises(ValueError, match="repeated: \\['a'\\]"):
        Layout((Block("a", "", "0", "1"), Block("a", "", "0", "1")))
    with pytest.raises(ValueError, match="expected an integer >= 0"):
        PAIR.resolve({"R": 1.0, "D": 2.0, "V": 1.0, "M": 0})


def test_the_table_writes_every_block_with_its_columns_and_bounds():
    lines = PAIR.table().splitlines()
    assert lines[0] == "| columns | meaning | min | max |"
    assert lines[2:] == [
        "| 0, 1 | own x, y (m) | $-R$ | $R$ |",
        "| 2 | speed (m/s) | $0$ | $2 V$ |",
        "| 3 : 3 + 2 (M - 1) | others x, y (m) | $-D$ | $D$ |",
        "| 3 + 2 (M - 1) : 4 + 2 (M - 1) | a flag | $0$ | $1$ |",
    ]


def test_a_record_repeats_its_fields_and_the_table_lists_them_within_one_record():
    layout = Layout(
        (
            Block("own", "own x, y (m)", "-R", "R", width=2),
            Record(
                "prey",
                "one record per prey",
                (
                    Block("offset", "prey minus own (m)", "-D", "D", width=2),
                    Block("free", "1 if free", "0", "1"),
                ),
                repeat="K",
            ),
        ),
        notation={"D": "2 R"},
    )
    columns = layout.resolve({"R": 1.0, "D": 2.0, "K": 2})
    assert columns.low.tolist() == [-1.0, -1.0, -2.0, -2.0, 0.0, -2.0, -2.0, 0.0]
    assert columns.slice("prey") == slice(2, 8) and layout.part("prey").field_offset("free") == 2
    assert layout.table().splitlines()[3:] == [
        "| 2 : 2 + 3 K | one record per prey: K records of 3 columns | | |",
        "| +0, +1 | prey minus own (m) | $-2 R$ | $2 R$ |",
        "| +2 | 1 if free | $0$ | $1$ |",
    ]
    with pytest.raises(ValueError, match="must not repeat on their own"):
        Record("r", "", (Block("a", "", "0", "1", repeat="K"),))


@pytest.mark.parametrize(("m", "n"), [(1, 5), (3, 10)])
def test_herding_kernels_write_the_columns_the_layout_names(m, n):
    env = herding_v0.parallel_env(num_herders=m, num_sheep=n, action_type="continuous")
    obs, infos = env.reset(seed=3)
    task, world = env.unwrapped.task, env.unwrapped.world
    columns = task.observation_columns
    assert columns.size == env.observation_space("herder_0").shape[0] == task.obs_size
    herders, sheep = world.herder_positions, world.sheep_positions
    com = sheep.mean(axis=0)
    goal = task.goal
    for i, agent in enumerate(env.agents):
        row = obs[agent].astype(np.float64)
        own = herders[i]
        np.testing.assert_allclose(row[columns.slice("own_position")], own, atol=1e-6)
        np.testing.assert_allclose(row[columns.slice("goal_offset")], goal - own, atol=1e-6)
        np.testing.assert_allclose(row[columns.slice("com_offset")], com - own, atol=1e-6)
        assert row[columns.start("d1")] == pytest.approx(np.hypot(*(goal - own)), abs=1e-5)
        assert row[columns.start("d2")] == pytest.approx(np.hypot(*(goal - com)), abs=1e-5)
        features = row[FEATURES]
        assert features.tolist() == pytest.approx(
            [infos[agent]["d1"], infos[agent]["d2"], infos[agent]["theta"]], abs=1e-5
        )
        others = row[columns.slice("other_herders")].reshape(-1, 2)
        expected = np.delete(herders, i, axis=0) - own
        np.testing.assert_allclose(others, expected, atol=1e-5)
        nearest = row[columns.slice("nearest_sheep")].reshape(-1, 2)
        distances = np.hypot(*(sheep - own).T)
        order = np.argsort(distances, kind="stable")[: task.observed_sheep]
        np.testing.assert_allclose(nearest, sheep[order] - own, atol=1e-5)


def test_herding_state_is_laid_out_as_its_layout_says():
    env = herding_v0.parallel_env(num_herders=2, num_sheep=4)
    env.reset(seed=1)
    task, world = env.unwrapped.task, env.unwrapped.world
    state = env.state().astype(np.float64)
    columns = task.state_columns
    assert columns.size == env.state_space.shape[0] == state.shape[0]
    np.testing.assert_allclose(
        state[columns.slice("herder_positions")], world.herder_positions.ravel(), atol=1e-6
    )
    np.testing.assert_allclose(
        state[columns.slice("sheep_positions")], world.sheep_positions.ravel(), atol=1e-6
    )
    np.testing.assert_allclose(state[columns.slice("goal")], task.goal, atol=1e-6)
    assert OBSERVATION.fixed_start("d1") == 9 and STATE.blocks[-1].name == "goal"


@pytest.mark.parametrize("name", ["herding_v0", "tracking_v0", "hunting_v0"])
def test_every_env_specification_states_its_layouts_tables(name):
    import importlib

    module = importlib.import_module(f"herd_marl.envs.{name}")
    task = importlib.import_module(f"herd_marl.tasks.{name.removesuffix('_v0')}")
    layouts = [v for v in vars(task).values() if isinstance(v, Layout)]
    assert len(layouts) >= 2
    for layout in layouts:
        assert layout.table() in module.__doc__
    assert "{{" not in module.__doc__ and module.env.__doc__.endswith(module.__doc__)


def test_fill_tables_refuses_a_missing_or_unknown_marker():
    from herd_marl.tasks.layout import fill_tables

    assert fill_tables("a\n{{x table}}\nb", {"x": PAIR}) == f"a\n{PAIR.table()}\nb"
    with pytest.raises(ValueError, match=r"has no \{\{y table\}\}"):
        fill_tables("{{x table}}", {"y": PAIR})
    with pytest.raises(ValueError, match=r"marker \{\{z table\}\} names no layout"):
        fill_tables("{{x table}} {{z table}}", {"x": PAIR})
