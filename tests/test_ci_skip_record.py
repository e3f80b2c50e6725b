"""CI's extras pass reruns what the core pass skipped: the conftest hook that lists them."""

import shutil
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def test_skipped_tests_and_modules_are_listed_once_each(tmp_path):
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
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(tmp_path)],
        cwd=tmp_path,
        env={"HERD_MARL_SKIPPED_TO": str(listing), "PATH": "/usr/bin:/bin"},
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    assert sorted(listing.read_text().splitlines()) == [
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
