"""benchmarks.scaling_replays: the six-command driver's geometry, the replays and their table."""

import json
import math

import numpy as np
import pytest

from benchmarks.scaling_replays import (
    AROUND_LEFT,
    AROUND_RIGHT,
    GO_TOWARD,
    STOP,
    VARIANTS,
    CommandDriver,
    main,
    parse_args,
)
from herd_marl.envs import herding_v0
from herd_marl.starts import settled_formation

CENTRE, GOAL = np.zeros(2), np.array([0.0, -5.0])  # "behind the flock" is +y


@pytest.mark.parametrize(
    ("herder", "expected"),
    [
        ((0.0, 2.0), GO_TOWARD),  # straight behind, 2 m off: push
        ((0.0, 1.0), STOP),  # behind but within the standoff: wait
        ((0.5, 2.0), GO_TOWARD),  # 14 degrees off, inside the 20 degree tolerance
        ((2.0, 0.0), AROUND_RIGHT),  # 90 degrees to the right of behind (seen from the goal)
        ((-2.0, 0.0), AROUND_LEFT),
        ((0.1, -2.0), AROUND_RIGHT),  # between flock and goal, slightly right: the short way
    ],
)
def test_the_driver_pushes_from_behind_and_otherwise_goes_around(herder, expected):
    driver = CommandDriver(tolerance_deg=20, standoff=1.2)
    assert driver.command(np.array(herder), CENTRE, GOAL) == expected
    turned = {AROUND_LEFT: AROUND_RIGHT, AROUND_RIGHT: AROUND_LEFT}.get(expected, expected)
    other_sense = CommandDriver(tolerance_deg=20, standoff=1.2, sense=-1)
    assert other_sense.command(np.array(herder), CENTRE, GOAL) == turned


def _angle_off_behind(env):
    world, goal = env.unwrapped.world, np.asarray(env.unwrapped.task.goal)
    centre = world.sheep_positions.mean(axis=0)
    behind, out = centre - goal, world.herder_positions[0] - centre
    return abs(math.atan2(behind[0] * out[1] - behind[1] * out[0], behind @ out))


def test_going_around_on_the_chosen_side_brings_the_herder_behind_the_flock():
    env = herding_v0.parallel_env(num_sheep=5, action_type="abstract")
    goal = np.asarray(env.unwrapped.task.goal, dtype=np.float64)
    centre = np.array([0.3, 0.2])  # the flock near the arena's centre
    sheep = settled_formation(5, env.unwrapped.task.flock_params) + centre
    behind = (centre - goal) / np.hypot(*(centre - goal))
    herder = centre + 2.0 * np.array([-behind[1], behind[0]])  # 90 degrees off behind
    options = {"herder_positions": [herder], "sheep_positions": sheep}
    for sense, closer in ((1, True), (-1, False)):
        env.reset(seed=0, options=options)
        start = _angle_off_behind(env)
        driver = CommandDriver(tolerance_deg=20, standoff=1.2, sense=sense)
        for _ in range(10):
            env.step(driver(env))
        assert (_angle_off_behind(env) < start) == closer


def test_the_variants_are_distinct_and_overlapping_seeds_are_refused(capsys):
    assert len(set(VARIANTS)) == len(VARIANTS) == 12
    with pytest.raises(SystemExit):
        parse_args(["--validation-seed", "30010"])
    assert "--validation-seed 30010 overlaps the held-out starts 30000-30049" in (
        capsys.readouterr().err
    )


def test_a_tiny_replay_writes_its_table_resumes_and_refuses_other_settings(tmp_path):
    out, docs = tmp_path / "run", tmp_path / "docs"
    flags = ["--sheep", "5", "--episodes", "2", "--learn-seeds", "0", "--learn-trials", "3"]
    main([*flags, "--out", str(out), "--docs", str(docs)])
    rows = [json.loads(line) for line in (out / "cells.jsonl").read_text().splitlines()]
    assert [r["part"] for r in rows] == ["variant"] * 12 + ["cell"]
    cell = rows[-1]
    assert cell["aa-independent"]["success_rate"] in (0.0, 0.5, 1.0)
    assert math.isclose(sum(cell["command_shares"].values()), 1.0) or not any(
        cell["command_shares"].values()
    )
    text = (docs / "scaling_replays.md").read_text()
    assert text == (out / "scaling_replays.md").read_text() and text.count("(chosen)") == 1
    rows[-1]["drive-from-behind"]["success_rate"] = 0.25  # a finished part is read back
    (out / "cells.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    main([*flags, "--out", str(out)])
    assert "| 5 | 0.25" in (out / "scaling_replays.md").read_text()
    lines = (out / "cells.jsonl").read_text().splitlines()  # a kill cut the last line short
    (out / "cells.jsonl").write_text("\n".join(lines[:-1]) + "\n" + lines[-1][:30])
    main([*flags, "--out", str(out)])
    again = (out / "cells.jsonl").read_text().splitlines()
    assert len(again) == 13 and json.loads(again[-1])["part"] == "cell"  # the cell ran again
    with pytest.raises(SystemExit, match="other settings"):
        main([*flags[:-1], "4", "--out", str(out)])


def test_a_pool_of_two_gives_the_table_of_one_process(tmp_path):
    """Variants and cells are independent within their phase: two local processes write the
    same rows (in their finishing order) and the same table as one process."""
    flags = ["--sheep", "5", "6", "--episodes", "2", "--learn-seeds", "0", "--learn-trials", "3"]
    one, pool = tmp_path / "one", tmp_path / "pool"
    main([*flags, "--out", str(one)])
    main([*flags, "--workers", "2", "--out", str(pool)])
    assert (pool / "scaling_replays.md").read_text() == (one / "scaling_replays.md").read_text()

    def rows(folder):
        lines = (folder / "cells.jsonl").read_text().splitlines()
        return sorted(lines, key=lambda line: json.dumps(json.loads(line), sort_keys=True))

    assert rows(pool) == rows(one) and len(rows(one)) == 14
