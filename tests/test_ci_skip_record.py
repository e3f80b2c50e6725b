"""CI's extras pass reruns what the core pass skipped: the conftest hook that lists them."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent


@pytest.mark.parametrize("workers", [[], ["-n", "2"]], ids=["one process", "two workers"])
def test_skipped_tests_and_modules_are_listed(tmp_path, workers):
    """Every skipped test and module is listed; under pytest-xdist (the suite's default) a
    worker and the controller may both list one, so CI reads the listing with ``sort -u``."""
    shutil.copy(HERE / "conftest.py", tmp_path / "conftest.py")
    (tmp_path / "test_some.py").write_text(
        "import pytest\n\n"
        "def test_runs():\n    assert True\n\n"
        "def test_needs_an_extra():\n    pytest.importorskip('no_such_module_here')\n\n"
        "@pytest.mark.skipif(True, reason='never here')\n"
        "def test_skipped_in_setup():\n    pass\n"
    )
    (tmp_path / "test_module.py").write_text(
        "import pytest\n\npytest.importorskip('no_such_module_here')\n\n"
        "def test_inside():\n    pass\n"
    )
    listing = tmp_path / "skipped.txt"
    done = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *workers, str(tmp_path)],
        cwd=tmp_path,
        env={"HERD_MARL_SKIPPED_TO": str(listing), "PATH": "/usr/bin:/bin"},
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    assert sorted(set(listing.read_text().splitlines())) == [
        "test_module.py",
        "test_some.py::test_needs_an_extra",
        "test_some.py::test_skipped_in_setup",
    ]


def test_nothing_is_listed_without_the_variable(tmp_path):
    shutil.copy(HERE / "conftest.py", tmp_path / "conftest.py")
    (tmp_path / "test_some.py").write_text(
        "import pytest\n\ndef test_needs_an_extra():\n    pytest.importorskip('no_such_x')\n"
    )
    done = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(tmp_path)],
        cwd=tmp_path,
        env={"PATH": "/usr/bin:/bin"},
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    assert not list(tmp_path.glob("*.txt"))
