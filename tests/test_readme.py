"""The README's environment specification is the env module's docstring, word for word."""

from pathlib import Path

import herd_marl.envs.herding_v0 as herding_v0

README = (Path(__file__).resolve().parents[1] / "README.md").read_text()


def test_readme_holds_the_herding_specification():
    assert herding_v0.__doc__.strip() in README


def _python_blocks() -> list[str]:
    blocks = []
    for part in README.split("```python\n")[1:]:
        blocks.append(part.split("```", 1)[0])
    return blocks


def test_readme_python_examples_run(tmp_path, monkeypatch):
    """Every Python block of the README runs as printed (training loops shortened)."""
    monkeypatch.chdir(tmp_path)
    blocks = _python_blocks()
    assert len(blocks) >= 2
    for code in blocks:
        exec(compile(code.replace("range(2000)", "range(3)"), "README.md", "exec"), {})
    assert (tmp_path / "aa.npz").exists()
