"""The checks every env module gets, parametrised over the modules found under herd_marl.envs.

A new module under ``herd_marl.envs`` is found by ``pkgutil`` (:func:`herd_marl.registry.discover`)
and runs every check here without an edit, with the variants and team argument its ``ENTRY``
declares; the checks that need committed data (golden digests) fail until
``python -m tests.regen_golden`` writes them. The checks themselves are in ``_env_checks``
(``tests/test_new_task.py`` runs them on a task added as two files).

Per golden case (module x action type x variant of ``_rollout.variants``): PettingZoo's AEC and
parallel API tests, its seed tests, its state and render tests, the committed rollout digest
(``python -m tests.regen_golden`` rewrites them when a change of dynamics is intended), and the
same-seed check. Per module and variant: pickle and deepcopy mid-episode while bodies touch.
Once: PettingZoo's max-cycles test per module, and a short run of the memory-growth figure.
"""

from __future__ import annotations

import pytest
from _env_checks import (
    COPIES,
    check_copy_continues,
    check_entry,
    check_limits,
    check_same_seed,
    check_too_many_agents,
)
from _pettingzoo_suite import pettingzoo_suite, quiet_suite_warnings
from _rollout import (
    GOLDEN_PATH,
    GOLDEN_SEED,
    GOLDEN_STEPS,
    env_modules,
    golden_cases,
    load_golden,
    rollout_digest,
    variants,
)
from pettingzoo.test import max_cycles_test

from benchmarks import throughput
from herd_marl.registry import discover

MODULES = env_modules()
CASES = golden_cases()
GOLDEN = load_golden()
COPY_CASES = [
    (name, variant) for name, kwargs in variants().items() for variant in kwargs if variant
] + [(name, {}) for name in MODULES]
TEAM_ARGUMENTS = {name: env.entry.team_argument for name, env in discover().items()}


@pytest.fixture(autouse=True)
def _quiet_expected_warnings():
    # roles with different spaces (hunters and learnable prey) are by design
    with quiet_suite_warnings(
        "Agents have different observation space", "Observations are different shapes"
    ):
        yield


def test_modules_are_found():
    assert {"herding_v0", "hunting_v0", "tracking_v0"} <= set(MODULES)


@pytest.mark.parametrize("name", sorted(MODULES))
def test_the_entry_describes_its_module(name):
    check_entry(MODULES[name])


def test_every_case_has_a_committed_golden_digest():
    missing = sorted(set(CASES) - set(GOLDEN))
    stale = sorted(set(GOLDEN) - set(CASES))
    assert not missing and not stale, (
        f"golden digests missing for {missing}, left over for {stale}: run "
        f"`python -m tests.regen_golden` and commit {GOLDEN_PATH.name}"
    )


@pytest.mark.golden
@pytest.mark.parametrize("key", sorted(CASES))
def test_rollout_matches_its_golden_digest(key):
    module, kwargs = CASES[key]
    digest = rollout_digest(module.parallel_env(**kwargs), GOLDEN_SEED, GOLDEN_STEPS)
    assert digest == GOLDEN.get(key), (
        f"{key}: the trajectory changed. If that is intended, run `python -m "
        "tests.regen_golden` and say so in the commit; otherwise the change broke determinism "
        "or the default dynamics"
    )


@pytest.mark.parametrize("key", sorted(CASES))
def test_same_seed_same_trajectory_other_seed_differs(key):
    check_same_seed(*CASES[key])


@pytest.mark.parametrize("key", sorted(CASES))
def test_pettingzoo_suite(key):
    module, kwargs = CASES[key]
    pettingzoo_suite(module, kwargs, api_cycles=200, seed_cycles=100)


@pytest.mark.parametrize("name", sorted(MODULES))
def test_max_cycles(name):
    max_cycles_test(MODULES[name])


@pytest.mark.parametrize("how", sorted(COPIES))
@pytest.mark.parametrize(("name", "variant"), COPY_CASES)
@pytest.mark.parametrize("action_type", ["abstract", "continuous"])
def test_a_copy_mid_episode_with_contacts_continues_like_the_original(
    name, variant, action_type, how
):
    check_copy_continues(MODULES[name], variant, action_type, how)


@pytest.mark.parametrize("action_type", ["abstract", "continuous"])
@pytest.mark.parametrize(("name", "variant"), COPY_CASES)
def test_observations_stay_finite_at_the_parameter_limits(name, variant, action_type):
    check_limits(MODULES[name], variant, action_type)


def test_memory_growth_figure_covers_every_env_and_stays_flat():
    covered = {name.split()[0] for name in throughput.memory_envs()}
    assert covered == set(MODULES), f"benchmarks.throughput.memory_envs() misses {set(MODULES)}"
    growth = throughput.reset_memory_growth(episodes=500, warm_up=300, steps=30)
    assert set(growth) == set(throughput.memory_envs())
    # a leak of ~1 KB per episode shows; allocator noise in so short a run stays below 2 KB
    assert all(value is None or value < 2048 for value in growth.values()), growth


@pytest.mark.parametrize("name", sorted(TEAM_ARGUMENTS))
def test_more_agents_than_can_ever_fit_are_rejected_up_front(name):
    check_too_many_agents(MODULES[name], TEAM_ARGUMENTS[name])


@pytest.mark.parametrize(
    ("name", "kwargs", "constraint"),
    [
        ("herding_v0", {"start_min_herder_com_distance": 8.0}, "start_min_herder_com_distance"),
        ("hunting_v0", {"start_min_distance": 8.0}, "start_min_distance"),
        ("tracking_v0", {"start_min_distance": 8.0}, "start_min_distance"),
    ],
)
def test_a_start_that_finds_no_room_names_the_constraint(name, kwargs, constraint):
    env = MODULES[name].parallel_env(**kwargs)
    with pytest.raises(RuntimeError, match=rf"found room; .*rejected by: {constraint} .*\(100%"):
        env.reset(seed=0)
