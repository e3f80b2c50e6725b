"""The README's environment specification is the env module's docstring, word for word."""

from pathlib import Path

import herd_marl.envs.herding_v0 as herding_v0

README = (Path(__file__).resolve().parents[1] / "README.md").read_text()


def test_readme_holds_the_herding_specification():
    assert herding_v0.__doc__.strip() in README


LEARNER_SECTION = "## Use with your learner"


def _python_blocks() -> list[str]:
    """The README's Python blocks, except the learner-library snippets: those need optional
    extras and are run by tests/test_learners_smoke.py."""
    head, _, rest = README.partition(LEARNER_SECTION)
    text = head + ("\n## " + rest.split("\n## ", 1)[1] if "\n## " in rest else "")
    blocks = []
    for part in text.split("```python\n")[1:]:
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


def test_readme_shows_the_committed_benchmark_tables():
    """The README's tables are the files the benchmarks wrote, not hand copies."""
    docs = Path(__file__).resolve().parents[1] / "docs"
    for name in (
        "multi_herder.md",
        "throughput.md",
        "single_herder/summary.md",
        "single_herder_variants/summary.md",
    ):
        assert (docs / name).read_text().strip() in README
    tasks = (docs / "tasks.md").read_text().strip().replace("### ", "#### ")
    assert tasks in README


def test_readme_prints_the_smallest_working_tree_and_links_the_search():
    docs = Path(__file__).resolve().parents[1] / "docs"
    assert (docs / "single_herder" / "smallest_tree.md").read_text().strip() in README
    assert "docs/single_herder/validation_sweep.md" in README
    assert (docs / "single_herder" / "validation_sweep.md").exists()
