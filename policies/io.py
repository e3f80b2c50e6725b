"""Saving and loading learners: one versioned ``.npz`` file holding JSON plus arrays.

**File format** (``FORMAT_NAME = "herd_marl.policies"``, ``FORMAT_VERSION = 1``).
A NumPy ``.npz`` archive (a zip, written with ``numpy.savez_compressed``, or ``numpy.savez``
with ``save(..., compress=False)``; read with ``allow_pickle=False``), whatever the file name.
Its members:

``meta``
    UTF-8 JSON as a ``uint8`` array (read it with ``bytes(np.load(path)["meta"]).decode()``)::

        {"format": "herd_marl.policies", "version": 1,
         "kind": "QLearner" | "IndependentLearners",
         "learners": {"<key>": <learner>, ...}}      # key "learner" for a single QLearner

    where ``<learner>`` is ``{"params": QLearner.params(), "representation":
    <representation>.to_dict(), "updates", "episodes", "alpha", "epsilon", "last_td_error",
    "last_delta_q", "rng_state"}`` and, for a tree, also ``"tree_rng_state"``. Floats are written
    by Python's ``repr`` and so round-trip exactly; Generator states are PCG64 state dicts.

``<key>/q``
    float64 ``(states, actions)``: the Q table (for a tree, one row per node ever created).
``<key>/uniforms``
    float64: the learner's unconsumed block of uniform variates (exploration continues exactly).
``<key>/records/<node>``
    float64 ``(n, n_features + 4)``: a tree leaf's buffered (features, action, delta-Q, target,
    episode) records (only non-empty leaves; files written before the episode column have
    ``n_features + 3`` columns and still load).

Errors: a missing file raises ``FileNotFoundError``; a folder, a file that is not a readable
``.npz`` archive of this format (a ``.npy`` array, random bytes, a truncated archive), or one
whose contents are inconsistent (a Q table of the wrong shape, or holding NaN or inf, which no
Q-learning update of finite rewards produces) raises :class:`PolicyFileError`; a file of another
format version raises :class:`PolicyVersionError`. Each message names the file and the reason.
A file is read member by member, each checked before its data is read: only ``.npy`` members of
a plain numeric dtype whose header's shape matches the member's size, at most
:data:`MAX_ARRAY_BYTES` declared in all, so a crafted file (a zip bomb, a header claiming a huge
shape, deeply nested metadata) is a :class:`PolicyFileError` too, never a ``MemoryError``.
``save`` creates missing parent folders, writes to a temporary file and renames it, so an
interrupted save never leaves a half-written policy behind.
"""

from __future__ import annotations

import io
import json
import math
import os
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from policies.dtb import RECORD_EXTRA, TreeRepresentation
from policies.independent import IndependentLearners
from policies.qlearner import QLearner
from policies.representation import QTable
from policies.schedules import schedule_from_dict
from policies.tabular import GridRepresentation

FORMAT_NAME = "herd_marl.policies"
"""The ``format`` of a policy file's ``meta`` JSON."""
FORMAT_VERSION = 1
"""The ``version`` this module writes and the only one it reads."""


class PolicyFileError(ValueError):
    """A policy file is corrupt, not a policy file, or inconsistent."""


class PolicyVersionError(PolicyFileError):
    """A policy file was written in a format version this code does not read."""


def _learner_entry(
    learner: QLearner,
    key: str,
    arrays: dict[str, np.ndarray],
    q: np.ndarray | None = None,
    records: Mapping[int, np.ndarray] | None = None,
) -> dict[str, Any]:
    rep = learner.representation
    if not isinstance(rep, (GridRepresentation, TreeRepresentation)):
        raise ValueError(
            f"representation {type(rep).__name__} cannot be saved; expected GridRepresentation "
            "or TreeRepresentation"
        )
    entry: dict[str, Any] = {
        "params": learner.params(),
        "representation": rep.to_dict(),
        "updates": learner.updates,
        "episodes": learner.episodes,
        "alpha": learner.alpha,
        "epsilon": learner.epsilon,
        "last_td_error": learner.last_td_error,
        "last_delta_q": learner.last_delta_q,
        "traces": [[s, a, e] for (s, a), e in learner.traces.items()],
    }
    rng_state, uniforms = learner.random_state()
    entry["rng_state"] = rng_state
    arrays[f"{key}/q"] = learner.table.to_array() if q is None else np.asarray(q, np.float64)
    arrays[f"{key}/uniforms"] = np.array(uniforms, dtype=np.float64)
    if isinstance(rep, TreeRepresentation):
        entry["tree_rng_state"] = rep.rng_state
        for node in rep.leaf_ids():
            recs = rep.records(node) if records is None else records[node]
            if len(recs):
                arrays[f"{key}/records/{node}"] = recs
    return entry


def save(
    learner: QLearner | IndependentLearners,
    path: str | os.PathLike[str],
    compress: bool = True,
    q: np.ndarray | None = None,
    records: Mapping[int, np.ndarray] | None = None,
) -> Path:
    """Write a learner (or independent learners) to ``path``; returns the path.

    Everything needed to continue exactly is written: parameters, Q values, the representation
    (the whole tree with its buffers), counters and Generator states. Missing parent folders
    are created, so a long training run never dies at its last step for want of a folder.
    ``compress=False`` writes the same members uncompressed: several times larger, but a tree
    with full record buffers saves in a tenth of the time (training checkpoints).

    ``q`` and ``records`` (a single ``QLearner`` only) are written in place of the learner's
    Q table and its tree's buffered records (``{leaf: array}`` as :meth:`TreeRepresentation.records`
    gives them): a batched learner, which keeps both in arrays, saves learner b without
    building Python copies of them first (``BatchedQLearners.save``).
    """
    if (q is not None or records is not None) and not isinstance(learner, QLearner):
        raise ValueError("q and records replace a single QLearner's; got IndependentLearners")
    arrays: dict[str, np.ndarray] = {}
    if isinstance(learner, QLearner):
        kind = "QLearner"
        entries = {"learner": _learner_entry(learner, "learner", arrays, q, records)}
    elif isinstance(learner, IndependentLearners):
        kind = "IndependentLearners"
        entries = {}
        for i, (agent, sub) in enumerate(learner.learners.items()):
            key = f"agent{i}"
            entries[key] = {"agent": agent, **_learner_entry(sub, key, arrays)}
    else:
        raise ValueError(
            f"learner={learner!r} is not valid; expected a QLearner or IndependentLearners"
        )
    meta = {"format": FORMAT_NAME, "version": FORMAT_VERSION, "kind": kind, "learners": entries}
    arrays["meta"] = np.frombuffer(json.dumps(meta).encode("utf-8"), dtype=np.uint8)
    target = Path(path)
    if target.is_dir():
        raise IsADirectoryError(f"cannot save to {str(target)!r}: it is a folder; expected a file")
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = target.with_name(target.name + ".tmp")
    with open(tmp, "wb") as fh:
        (np.savez_compressed if compress else np.savez)(fh, **arrays)  # type: ignore[operator]
    os.replace(tmp, target)
    return target


def _rebuild_learner(entry: dict[str, Any], key: str, arrays: Any) -> QLearner:
    rep_data = entry["representation"]
    rep_type = rep_data.get("type")
    if rep_type == "GridRepresentation":
        rep: GridRepresentation | TreeRepresentation = GridRepresentation.from_dict(rep_data)
    elif rep_type == "TreeRepresentation":
        n_nodes = len(rep_data["nodes"])
        width = len(rep_data["params"]["low"]) + RECORD_EXTRA
        records = [
            arrays[f"{key}/records/{n}"]
            if f"{key}/records/{n}" in arrays.files
            else np.zeros((0, width))
            for n in range(n_nodes)
        ]
        rep = TreeRepresentation.from_dict(rep_data, records, entry["tree_rng_state"])
    else:
        raise PolicyFileError(f"unknown representation type {rep_type!r}")
    params = entry["params"]
    learner = QLearner(
        rep,
        params["n_actions"],
        alpha=schedule_from_dict(params["alpha"]),
        gamma=params["gamma"],
        epsilon=schedule_from_dict(params["epsilon"]),
        seed=params["seed"],
        initial_q=params["initial_q"],
        trace_decay=params.get("trace_decay", 0.0),
    )
    q = np.asarray(arrays[f"{key}/q"], dtype=np.float64)
    if q.shape != (rep.size, learner.n_actions):
        raise PolicyFileError(
            f"Q table of {key} has shape {q.shape}; expected ({rep.size}, {learner.n_actions})"
        )
    bad = int(np.count_nonzero(~np.isfinite(q)))
    if bad:
        raise PolicyFileError(
            f"Q table of {key} holds {bad} of {q.size} values that are NaN or inf; a saved "
            "learner's Q values are finite"
        )
    learner.table = QTable.from_array(q)
    learner.updates = int(entry["updates"])
    learner.episodes = int(entry["episodes"])
    learner.alpha = float(entry["alpha"])
    learner.epsilon = float(entry["epsilon"])
    learner.last_td_error = float(entry["last_td_error"])
    learner.traces = {(int(t[0]), int(t[1])): float(t[2]) for t in entry.get("traces", [])}
    learner.last_delta_q = float(entry["last_delta_q"])
    learner.set_random_state(
        entry["rng_state"], np.asarray(arrays[f"{key}/uniforms"], dtype=np.float64).tolist()
    )
    return learner


def load(path: str | os.PathLike[str]) -> QLearner | IndependentLearners:
    """Read a learner written by :func:`save`.

    Raises:
        FileNotFoundError: ``path`` does not exist.
        PolicyFileError: the file is unreadable, not a policy file, or inconsistent.
        PolicyVersionError: the file's format version is not :data:`FORMAT_VERSION`.
    """
    target = Path(path)
    if target.is_dir():
        raise PolicyFileError(
            f"policy file {str(target)!r} is a folder; expected a .npz file written by "
            "policies.save"
        )
    if not target.exists():
        raise FileNotFoundError(f"policy file {str(target)!r} does not exist")
    try:
        raw = target.read_bytes()
    except OSError as exc:
        raise PolicyFileError(f"policy file {str(target)!r} cannot be read: {exc}") from exc
    if not raw.startswith(_ZIP_MAGIC):
        raise PolicyFileError(
            f"policy file {str(target)!r} is not a policy file: {_describe_start(raw)}; "
            "expected a .npz archive written by policies.save"
        )
    try:
        arrays = _read_arrays(raw)
    except (zipfile.BadZipFile, OSError, ValueError, EOFError, KeyError) as exc:
        raise PolicyFileError(
            f"policy file {str(target)!r} is corrupt or not a policy file: {exc}"
        ) from exc
    if "meta" not in arrays:
        raise PolicyFileError(f"policy file {str(target)!r} has no 'meta' entry")
    try:
        meta = json.loads(arrays["meta"].tobytes().decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise PolicyFileError(
            f"policy file {str(target)!r} has unreadable metadata: {exc}"
        ) from exc
    if not isinstance(meta, dict) or meta.get("format") != FORMAT_NAME:
        raise PolicyFileError(
            f"policy file {str(target)!r} is not a {FORMAT_NAME} file "
            f"(format {meta.get('format') if isinstance(meta, dict) else None!r})"
        )
    if meta.get("version") != FORMAT_VERSION:
        raise PolicyVersionError(
            f"policy file {str(target)!r} has format version {meta.get('version')!r}; this code "
            f"reads version {FORMAT_VERSION}"
        )
    store = _ArrayStore(arrays)
    try:
        if meta["kind"] == "QLearner":
            return _rebuild_learner(meta["learners"]["learner"], "learner", store)
        if meta["kind"] == "IndependentLearners":
            learners = {
                entry["agent"]: _rebuild_learner(entry, key, store)
                for key, entry in meta["learners"].items()
            }
            return IndependentLearners(learners)
        raise PolicyFileError(f"unknown learner kind {meta['kind']!r}")
    except PolicyFileError as exc:
        raise PolicyFileError(f"policy file {str(target)!r}: {exc}") from exc
    except (KeyError, TypeError, ValueError, IndexError, AttributeError, RecursionError) as exc:
        raise PolicyFileError(
            f"policy file {str(target)!r} is inconsistent ({type(exc).__name__}: {exc})"
        ) from exc


MAX_ARRAY_BYTES = 1 << 29
"""The most bytes (512 MiB) that the arrays of one policy file may declare, summed: a file
claiming more is refused before anything is decompressed or allocated (a zip bomb, a header
with a huge shape). The largest policies written here (CA's 8,192 x 33 Q table, a tree's
records) take a few MB."""


def _read_arrays(raw: bytes) -> dict[str, np.ndarray]:
    """The ``.npy`` members of the zip ``raw``, each checked before its data is read: the
    archive's declared sizes against :data:`MAX_ARRAY_BYTES`, every member a ``.npy`` array of
    a plain dtype whose header's shape accounts for exactly the member's size. Raises
    ``ValueError`` (or ``zipfile.BadZipFile``) saying what is wrong."""
    with zipfile.ZipFile(io.BytesIO(raw)) as archive:
        members = archive.infolist()
        declared = sum(m.file_size for m in members)
        if declared > MAX_ARRAY_BYTES:
            raise ValueError(
                f"its members declare {declared:,} bytes uncompressed, more than the "
                f"{MAX_ARRAY_BYTES:,} a policy file may hold"
            )
        arrays = {}
        for member in members:
            if not member.filename.endswith(".npy"):
                raise ValueError(f"member {member.filename!r} is not a NumPy array (.npy)")
            with archive.open(member) as stream:
                arrays[member.filename[:-4]] = _read_member(stream, member)
    return arrays


def _read_member(stream: Any, member: zipfile.ZipInfo) -> np.ndarray:
    """One ``.npy`` member, its header checked against the member's size before its data is
    read (so a header claiming a huge shape allocates nothing)."""
    name = member.filename
    major, minor = np.lib.format.read_magic(stream)
    readers = {1: np.lib.format.read_array_header_1_0, 2: np.lib.format.read_array_header_2_0}
    if major not in readers:
        raise ValueError(f"member {name!r} is a .npy of format {major}.{minor}; expected 1 or 2")
    shape, fortran_order, dtype = readers[major](stream)
    if dtype.hasobject or dtype.fields is not None or dtype.itemsize == 0:
        raise ValueError(f"member {name!r} has dtype {dtype}; expected a plain numeric dtype")
    nbytes = math.prod(shape) * dtype.itemsize
    left = member.file_size - stream.tell()
    if nbytes != left:
        raise ValueError(
            f"member {name!r} declares shape {shape} of {dtype} ({nbytes:,} bytes) but holds "
            f"{left:,} bytes of data"
        )
    data = stream.read(nbytes)
    if len(data) != nbytes:
        raise ValueError(f"member {name!r} ends after {len(data):,} of {nbytes:,} bytes")
    flat = np.frombuffer(bytearray(data), dtype=dtype)
    return flat.reshape(shape, order="F" if fortran_order else "C")


_ZIP_MAGIC = (b"PK\x03\x04", b"PK\x05\x06")
"""The first bytes of a zip archive (with members, and empty): every ``.npz`` starts so."""


def _describe_start(raw: bytes) -> str:
    """What a file that is not a zip archive looks like, for the error message."""
    if not raw:
        return "the file is empty"
    if raw.startswith(b"\x93NUMPY"):
        return "it is a single NumPy array (.npy), not an archive"
    return f"it starts with the bytes {raw[:8]!r}, not a zip archive's"


class _ArrayStore:
    """Dict-of-arrays with an ``npz``-like ``files`` attribute."""

    def __init__(self, arrays: dict[str, np.ndarray]) -> None:
        self._arrays = arrays
        self.files = set(arrays)

    def __getitem__(self, key: str) -> np.ndarray:
        try:
            return self._arrays[key]
        except KeyError:
            raise KeyError(f"missing array {key!r}") from None
