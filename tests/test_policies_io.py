"""save / load: exact round trips, the file format, and the errors for bad files."""

from __future__ import annotations

import io
import json
import math
import re
import tracemalloc
import zipfile
from pathlib import Path

import numpy as np
import pytest
from gymnasium.spaces import Discrete

from policies import (
    FORMAT_VERSION,
    ExponentialDecay,
    GridRepresentation,
    IndependentLearners,
    PolicyFileError,
    PolicyVersionError,
    QLearner,
    TreeRepresentation,
    load,
    save,
)


def points(n: int, seed: int) -> list[tuple[float, ...]]:
    rng = np.random.default_rng(seed)
    return [
        tuple(p) for p in rng.uniform((0, 0, -math.pi), (6.4, 6.4, math.pi), size=(n, 3)).tolist()
    ]


def train(learner: QLearner, n: int, seed: int) -> None:
    """Synthetic experience whose reward depends on the sign of theta (the tree splits)."""
    pts = points(n + 1, seed)
    rng = np.random.default_rng(seed + 1)
    for i in range(n):
        f, f2 = pts[i], pts[i + 1]
        a = learner.act(f)
        r = (5.0 if f[2] >= 0 else 0.0) + (a == 2) + rng.standard_normal()
        learner.update(f, a, r, f2, bool(i % 50 == 49))
        if i % 50 == 49:
            learner.end_episode()


def assert_same_learner(a: QLearner, b: QLearner) -> None:
    np.testing.assert_array_equal(a.table.to_array(), b.table.to_array())
    assert a.params() == b.params()
    assert a.representation.to_dict() == b.representation.to_dict()
    assert (a.updates, a.episodes, a.alpha, a.epsilon) == (
        b.updates,
        b.episodes,
        b.alpha,
        b.epsilon,
    )
    assert (a.last_td_error, a.last_delta_q) == (b.last_td_error, b.last_delta_q)


def grid_learner() -> QLearner:
    learner = QLearner(
        GridRepresentation(),
        6,
        alpha=0.2,
        gamma=0.95,
        epsilon=ExponentialDecay(0.5, 0.99, 0.05),
        seed=7,
    )
    train(learner, 5000, 0)
    return learner


def tree_learner(require_split: bool = True, **kwargs: object) -> QLearner:
    learner = QLearner(TreeRepresentation(seed=3, n_s=500, **kwargs), 6, seed=4)  # type: ignore[arg-type]
    train(learner, 6000, 1)
    if require_split:
        assert learner.representation.splits, "the fixture should have grown a tree"
    return learner


@pytest.mark.parametrize("make", [grid_learner, tree_learner], ids=["grid", "tree"])
def test_round_trip_is_exact(make: object, tmp_path: Path) -> None:
    learner = make()  # type: ignore[operator]
    path = save(learner, tmp_path / "policy.npz")
    copy = load(path)
    assert isinstance(copy, QLearner)
    assert_same_learner(learner, copy)
    pts = points(1000, 9)
    for p in pts:
        np.testing.assert_array_equal(learner.q_values(p), copy.q_values(p))
    assert [learner.greedy_action(p) for p in pts] == [copy.greedy_action(p) for p in pts]


def test_tree_round_trip_keeps_buffers_and_continues_identically(tmp_path: Path) -> None:
    learner = tree_learner()
    copy = load(save(learner, tmp_path / "tree.npz"))
    assert isinstance(copy, QLearner)
    tree, tree_copy = learner.representation, copy.representation
    assert isinstance(tree, TreeRepresentation) and isinstance(tree_copy, TreeRepresentation)
    for n in range(tree.nodes_created):
        np.testing.assert_array_equal(tree.records(n), tree_copy.records(n))
    assert tree_copy.splits == tree.splits
    # both continue with the same exploration, sampling and splits
    train(learner, 4000, 2)
    train(copy, 4000, 2)
    assert_same_learner(learner, copy)
    assert len(tree.splits) > 0


def test_round_trip_of_tree_variants(tmp_path: Path) -> None:
    for kwargs in (
        {"policy_gate_z": 3.0, "split_dims": (1, 2), "max_depth": 4},
        {"merge_siblings": True, "max_nodes": 31},
        {"m_o_permutations": 3, "m_o_percentile": 50.0},
    ):
        learner = tree_learner(False, **kwargs)
        copy = load(save(learner, tmp_path / "variant.npz"))
        assert isinstance(copy, QLearner)
        assert_same_learner(learner, copy)
        assert copy.representation.params() == learner.representation.params()


def test_independent_learners_round_trip(tmp_path: Path) -> None:
    class Env:
        possible_agents = ("herder_0", "herder_1")

        def action_space(self, agent: str) -> Discrete:
            return Discrete(6)

    team = IndependentLearners.for_env(Env(), lambda s: TreeRepresentation(seed=s, n_s=500))
    for agent in team:
        train(team[agent], 2000, hash(agent) % 100)
    copy = load(save(team, tmp_path / "team.npz"))
    assert isinstance(copy, IndependentLearners)
    assert copy.agents == team.agents
    for agent in team:
        assert_same_learner(team[agent], copy[agent])


def test_file_format_is_documented_json_plus_arrays(tmp_path: Path) -> None:
    path = save(grid_learner(), tmp_path / "policy.bin")  # any name; no suffix is added
    assert path.exists() and not (tmp_path / "policy.bin.npz").exists()
    with np.load(path, allow_pickle=False) as npz:
        meta = json.loads(bytes(npz["meta"]).decode())
        assert {"learner/q", "learner/uniforms"} <= set(npz.files)
        assert npz["learner/q"].shape == (8192, 6)
    assert meta["format"] == "herd_marl.policies"
    assert meta["version"] == FORMAT_VERSION == 1
    assert meta["kind"] == "QLearner"
    assert meta["learners"]["learner"]["params"]["gamma"] == 0.95
    assert not list(tmp_path.glob("*.tmp"))


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match=r"nothing\.npz.* does not exist"):
        load(tmp_path / "nothing.npz")


def test_corrupt_files(tmp_path: Path) -> None:
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"this is not a zip archive")
    with pytest.raises(PolicyFileError, match=r"garbage\.npz.* not a policy file"):
        load(garbage)
    good = save(grid_learner(), tmp_path / "good.npz")
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    with pytest.raises(PolicyFileError, match=r"truncated\.npz"):
        load(truncated)
    flipped = tmp_path / "flipped.npz"
    raw = bytearray(good.read_bytes())
    raw[len(raw) // 3] ^= 0xFF
    flipped.write_bytes(bytes(raw))
    with pytest.raises(PolicyFileError, match=r"flipped\.npz"):
        load(flipped)


def _rewrite_meta(src: Path, dst: Path, edit: object) -> None:
    with np.load(src, allow_pickle=False) as npz:
        arrays = {k: npz[k] for k in npz.files}
    meta = json.loads(bytes(arrays["meta"]).decode())
    edit(meta)  # type: ignore[operator]
    arrays["meta"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    with open(dst, "wb") as fh:
        np.savez(fh, **arrays)


def test_version_mismatch(tmp_path: Path) -> None:
    good = save(grid_learner(), tmp_path / "good.npz")
    future = tmp_path / "future.npz"
    _rewrite_meta(good, future, lambda m: m.update(version=99))
    with pytest.raises(
        PolicyVersionError, match=r"future\.npz.* version 99; this code reads version 1"
    ):
        load(future)


def test_not_a_policy_file_and_inconsistent_contents(tmp_path: Path) -> None:
    other = tmp_path / "other.npz"
    np.savez(other, weights=np.zeros(3))
    with pytest.raises(PolicyFileError, match=r"other\.npz.* no 'meta' entry"):
        load(other)
    good = save(grid_learner(), tmp_path / "good.npz")
    foreign = tmp_path / "foreign.npz"
    _rewrite_meta(good, foreign, lambda m: m.update(format="someone.else"))
    with pytest.raises(PolicyFileError, match=r"not a herd_marl\.policies file"):
        load(foreign)
    broken = tmp_path / "broken.npz"
    _rewrite_meta(good, broken, lambda m: m["learners"]["learner"].pop("params"))
    with pytest.raises(PolicyFileError, match=r"broken\.npz.* inconsistent"):
        load(broken)
    with zipfile.ZipFile(good) as zf:
        assert "meta.npy" in zf.namelist()


def test_save_creates_missing_parent_folders(tmp_path: Path) -> None:
    """A trained policy is never lost at its last step for want of a folder."""
    learner = grid_learner()
    path = save(learner, tmp_path / "results" / "deep" / "aa.npz")
    assert path == tmp_path / "results" / "deep" / "aa.npz"
    assert_same_learner(learner, load(path))  # type: ignore[arg-type]
    assert [p.name for p in path.parent.iterdir()] == ["aa.npz"]  # no .tmp left behind
    with pytest.raises(IsADirectoryError, match=r"deep.* is a folder"):
        save(learner, path.parent)


def _npy(path: Path) -> Path:
    np.save(path, np.zeros((4, 6)))
    return path


def _folder(path: Path) -> Path:
    path.mkdir()
    return path


def _random_bytes(path: Path) -> Path:
    path.write_bytes(np.random.default_rng(0).bytes(4096))
    return path


def _empty(path: Path) -> Path:
    path.write_bytes(b"")
    return path


def _all_nan_q(path: Path) -> Path:
    with np.load(save(grid_learner(), path.with_name("good.npz")), allow_pickle=False) as npz:
        arrays = {k: npz[k] for k in npz.files}
    arrays["learner/q"] = np.full_like(arrays["learner/q"], np.nan)
    with open(path, "wb") as fh:
        np.savez(fh, **arrays)
    return path


@pytest.mark.parametrize(
    ("name", "make", "reason"),
    [
        ("array.npy", _npy, r"single NumPy array \(\.npy\)"),
        ("folder.npz", _folder, r"is a folder"),
        ("random.npz", _random_bytes, r"not a policy file: it starts with the bytes"),
        ("empty.npz", _empty, r"the file is empty"),
        ("nan.npz", _all_nan_q, r"Q table of learner holds 49152 of 49152 values that are NaN"),
    ],
    ids=["npy", "folder", "random-bytes", "empty", "all-nan-q"],
)
def test_odd_files_raise_policy_file_error(tmp_path: Path, name, make, reason) -> None:
    """Each names the file and what is wrong with it, never a TypeError or numpy's advice."""
    path = make(tmp_path / name)
    with pytest.raises(PolicyFileError, match=re.escape(name) + ".*" + reason) as info:
        load(path)
    assert "allow_pickle" not in str(info.value)


def test_save_rejects_other_objects(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match=r"learner="):
        save("not a learner", tmp_path / "x.npz")  # type: ignore[arg-type]


def test_hand_built_tree_round_trips_as_strict_json(tmp_path: Path) -> None:
    tree = TreeRepresentation(seed=0)
    learner = QLearner(tree, 6, seed=0)
    left, _ = tree.split_leaf(0, 2, 0.0, learner.table)
    tree.split_leaf(left, 1, 2.5, learner.table)
    learner.table.rows[left][3] = 1.5
    path = save(learner, tmp_path / "hand.npz")
    with np.load(path, allow_pickle=False) as npz:
        text = bytes(npz["meta"]).decode()

    def reject(constant: str) -> None:
        raise AssertionError(f"non-standard JSON constant {constant}")

    json.loads(text, parse_constant=reject)
    copy = load(path)
    assert isinstance(copy, QLearner)
    assert_same_learner(learner, copy)
    assert copy.representation.splits[0].m is None


def _members(path: Path, members: dict[str, bytes], compression: int = zipfile.ZIP_STORED) -> Path:
    """A zip at ``path`` holding a good policy's members, with ``members`` added or replaced."""
    good = save(grid_learner(), path.with_name("good.npz"), compress=False)
    with zipfile.ZipFile(good) as zf:
        kept = {name: zf.read(name) for name in zf.namelist()}
    kept.update(members)
    with zipfile.ZipFile(path, "w", compression) as zf:
        for name, data in kept.items():
            zf.writestr(name, data)
    return path


def _npy_bytes(array: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    np.save(buffer, array)
    return buffer.getvalue()


def _text_member(path: Path) -> Path:
    return _members(path, {"notes.txt": b"not an array"})


def _huge_shape(path: Path) -> Path:
    """A header claiming a (10**6, 10**6) float64 array over 16 bytes of data."""
    buffer = io.BytesIO()
    header = {"descr": "<f8", "fortran_order": False, "shape": (10**6, 10**6)}
    np.lib.format.write_array_header_1_0(buffer, header)
    return _members(path, {"learner/q.npy": buffer.getvalue() + bytes(16)})


def _object_member(path: Path) -> Path:
    return _members(path, {"learner/q.npy": _npy_bytes(np.array([None, 1], dtype=object))})


def _deep_meta(path: Path) -> Path:
    text = "[" * 100_000 + "]" * 100_000
    meta = np.frombuffer(text.encode(), dtype=np.uint8)
    return _members(path, {"meta.npy": _npy_bytes(meta)})


def _meta_of_wrong_shape(path: Path) -> Path:
    good = save(grid_learner(), path.with_name("good.npz"))
    _rewrite_meta(good, path, lambda m: m.update(kind="IndependentLearners", learners=[1, 2]))
    return path


def _zip_bomb(path: Path) -> Path:
    """A good policy plus 1 GiB of zeros deflated to about a megabyte, as one more array."""
    gib = 1 << 30
    header = _npy_bytes(np.zeros(0, dtype=np.uint8)).replace(b"(0,)", f"({gib},)".encode())
    _members(path, {})
    with zipfile.ZipFile(path, "a", zipfile.ZIP_DEFLATED) as zf, zf.open("bomb.npy", "w") as f:
        f.write(header)
        chunk = bytes(1 << 24)
        for _ in range(gib // len(chunk)):
            f.write(chunk)
    return path


@pytest.mark.parametrize(
    ("make", "reason"),
    [
        (_text_member, r"member 'notes\.txt' is not a NumPy array \(\.npy\)"),
        (_huge_shape, r"declares shape \(1000000, 1000000\) of float64 .* but holds 16 bytes"),
        (_object_member, r"member 'learner/q\.npy' has dtype object; expected a plain numeric"),
        (_deep_meta, r"unreadable metadata: maximum recursion depth"),
        (_meta_of_wrong_shape, r"inconsistent \(AttributeError"),
    ],
    ids=["text-member", "huge-shape", "object-dtype", "deep-meta", "learners-a-list"],
)
def test_crafted_files_raise_policy_file_error(tmp_path: Path, make, reason) -> None:
    """A file built to get past the checks still gets a PolicyFileError naming it."""
    path = make(tmp_path / "crafted.npz")
    with pytest.raises(PolicyFileError, match=r"crafted\.npz.*" + reason):
        load(path)


def test_a_zip_bomb_is_refused_before_it_is_decompressed(tmp_path: Path) -> None:
    path = _zip_bomb(tmp_path / "bomb.npz")
    assert path.stat().st_size < 2 << 20
    tracemalloc.start()
    try:
        with pytest.raises(PolicyFileError, match=r"bomb\.npz.* declare 1,07\d,\d{3},\d{3} bytes"):
            load(path)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 16 << 20  # the file and the archive's index, never the 1 GiB inside
