"""The run folder's lock (``benchmarks.processes.RunLock``): one live run per
folder, no ``run.lock`` left after a run ends, and a lock file left by a killed run taken over."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from benchmarks import processes
from benchmarks.processes import LOCK_NAME, RunLock, RunLockedError

ROOT = Path(__file__).resolve().parents[1]
HOLDER = (
    "import sys\n"
    "from pathlib import Path\n"
    "from benchmarks.processes import RunLock\n"
    "with RunLock(Path(sys.argv[1])):\n"
    "    print('locked', flush=True)\n"
    "    sys.stdin.readline()\n"
)
"""A run in another process: holds the folder until its standard input is closed."""


def _holder(folder: Path) -> subprocess.Popen[str]:
    process = subprocess.Popen(
        [sys.executable, "-c", HOLDER, str(folder)],
        cwd=ROOT,
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    assert process.stdout is not None and process.stdout.readline() == "locked\n"
    return process


def test_a_clean_exit_removes_the_lock_file(tmp_path):
    with RunLock(tmp_path) as lock:
        holder = json.loads((tmp_path / LOCK_NAME).read_text())
        assert holder["pid"] == os.getpid() and lock.path == tmp_path / LOCK_NAME
    assert not (tmp_path / LOCK_NAME).exists()
    with RunLock(tmp_path):  # and the folder can be taken again
        pass
    assert list(tmp_path.iterdir()) == []


def test_an_exception_that_ends_the_run_removes_the_lock_file(tmp_path):
    with pytest.raises(KeyError, match="boom"), RunLock(tmp_path):
        raise KeyError("boom")
    assert not (tmp_path / LOCK_NAME).exists()


def test_a_refused_run_leaves_the_holders_lock_file(tmp_path):
    with RunLock(tmp_path):
        with pytest.raises(RunLockedError, match=f'"pid": {os.getpid()}'), RunLock(tmp_path):
            pass
        assert json.loads((tmp_path / LOCK_NAME).read_text())["pid"] == os.getpid()
    assert not (tmp_path / LOCK_NAME).exists()


def test_a_live_run_in_another_process_refuses_a_second_one(tmp_path):
    process = _holder(tmp_path)
    try:
        with pytest.raises(RunLockedError, match=f'"pid": {process.pid}'), RunLock(tmp_path):
            pass
    finally:
        assert process.stdin is not None
        process.stdin.close()  # the holder's run ends cleanly
        assert process.wait(timeout=30) == 0
    assert not (tmp_path / LOCK_NAME).exists()


def test_the_lock_file_of_a_killed_run_is_taken_over(tmp_path):
    process = _holder(tmp_path)
    process.send_signal(signal.SIGKILL)
    process.wait(timeout=30)
    assert json.loads((tmp_path / LOCK_NAME).read_text())["pid"] == process.pid  # left behind
    with RunLock(tmp_path):
        assert json.loads((tmp_path / LOCK_NAME).read_text())["pid"] == os.getpid()
    assert not (tmp_path / LOCK_NAME).exists()


def test_a_run_that_opened_the_file_its_holder_removes_locks_the_next_one(tmp_path, monkeypatch):
    """B opens run.lock while A holds it; A ends (removes the file, releases its lock) before B
    locks: B's lock on the removed file would protect nothing, so B locks the file at the path,
    and a third run C is refused."""
    first = RunLock(tmp_path).__enter__()
    real_try_lock = processes._try_lock
    calls = []

    def first_ends_meanwhile(handle):
        calls.append(handle)
        if len(calls) == 1:
            first.__exit__(None, None, None)  # between B's open and B's lock
            assert not (tmp_path / LOCK_NAME).exists()
        return real_try_lock(handle)

    monkeypatch.setattr(processes, "_try_lock", first_ends_meanwhile)
    with RunLock(tmp_path):
        assert len(calls) == 2  # the removed file, then the new one
        monkeypatch.setattr(processes, "_try_lock", real_try_lock)
        assert json.loads((tmp_path / LOCK_NAME).read_text())["pid"] == os.getpid()
        with pytest.raises(RunLockedError), RunLock(tmp_path):
            pass
    assert not (tmp_path / LOCK_NAME).exists()


_FOLDER_STUDIES = {
    "scaling": ["--herders", "1", "--sheep", "5", "--episodes", "2", "--policies", "random"],
    "scaling_replays": ["--sheep", "5", "--episodes", "2"],
    "multi_herder": [],
    "tasks": ["--episodes", "2"],
    "backends": ["--trials", "30", "--at", "20", "--window", "10"],
    "vector_fidelity": [],
}
_FILE_STUDIES = {
    "lockstep": [],
    "throughput": ["--seconds", "0.1"],
    "first_use": [],
    "learners": ["--steps", "10"],
}


@pytest.mark.parametrize("study", [*_FOLDER_STUDIES, *_FILE_STUDIES])
def test_every_study_refuses_a_busy_run_before_any_work(tmp_path, capsys, study):
    """Two runs into one --out: the second ends at once (status 2, the holder named), writes
    nothing, and leaves the first one's lock in place."""
    if study == "multi_herder":  # it names a missing torch first, before any folder
        pytest.importorskip("torch", reason="the 'torch' extra: pip install -e '.[torch]'")
    module = __import__(f"benchmarks.{study}", fromlist=["main"])
    if study in _FOLDER_STUDIES:
        folder = out = tmp_path / "run"
        args, name = _FOLDER_STUDIES[study], LOCK_NAME
    else:
        folder, out = tmp_path, tmp_path / f"{study}.json"
        args, name = _FILE_STUDIES[study], f"{out.name}.lock"
    docs = [] if study == "learners" else ["--docs", str(tmp_path / "docs")]
    folder.mkdir(exist_ok=True)
    with RunLock(folder, name):
        with pytest.raises(SystemExit) as exit_info:
            module.main([*args, "--out", str(out), *docs])
        assert exit_info.value.code == 2
        message = capsys.readouterr().err
        assert "is in use by another run" in message and f'"pid": {os.getpid()}' in message
        assert sorted(p.name for p in folder.iterdir()) == [name]
        expected = [folder.name] if out is folder else [name]
        assert sorted(p.name for p in tmp_path.iterdir()) == expected  # no --docs either
