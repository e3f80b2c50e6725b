"""The README is short, its commands are the ones CI runs, its code runs, and every number of
its headline results is in the committed docs/ file each result links."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()

QUICKSTART = (
    'python3 -m venv .venv && . .venv/bin/activate && pip install -e ".[paper]" && '
    "python -m benchmarks.single_herder",
    'python3 -m venv .venv && . .venv/bin/activate && pip install -e ".[test,dev,paper]" && '
    "python -m pytest -q",
)


def _section(title: str) -> str:
    """The text of the README's ``## title`` section."""
    assert f"\n## {title}\n" in README, f"README has no '## {title}' section"
    return README.split(f"\n## {title}\n", 1)[1].split("\n## ", 1)[0]


def test_readme_is_short():
    assert len(README.splitlines()) <= 200


def test_quickstart_commands_are_kept_and_ci_runs_the_test_command():
    quickstart = _section("Quickstart")
    for command in QUICKSTART:
        assert command in quickstart
    ci = (ROOT / ".ci" / "run").read_text()
    assert 'pip install -e ".[test,dev,paper]"\n' in ci and "\npython -m pytest -q\n" in ci


def test_readme_python_examples_run(tmp_path, monkeypatch):
    """Every Python block of the README runs as printed."""
    monkeypatch.chdir(tmp_path)
    blocks = [part.split("```", 1)[0] for part in README.split("```python\n")[1:]]
    assert blocks
    for code in blocks:
        exec(compile(code, "README.md", "exec"), {})


def test_readme_pictures_are_the_committed_gif_and_heat_map():
    pictures = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", README)
    assert pictures == ["docs/envs/herding_v0.gif", "docs/scaling.png"]
    assert all((ROOT / picture).stat().st_size < 1_000_000 for picture in pictures)


def test_every_relative_link_of_the_readme_exists():
    links = [t for t in re.findall(r"\]\(([^)#]+)", README) if "://" not in t]
    assert len(links) >= 15
    missing = [t for t in links if not (ROOT / t).exists()]
    assert not missing, missing


_NUMBER = re.compile(r"\d+(?:[.,]\d+)*x?")


def _numbers(text: str) -> list[str]:
    """The numbers a text states, leaving out link targets and inline code (commands, names)."""
    text = re.sub(r"\]\([^)]*\)", "]", text)
    text = re.sub(r"`[^`]*`", "", text)
    return _NUMBER.findall(text)


def _check_bullet_numbers(bullet: str) -> None:
    """Every number ``bullet`` states is in the docs/ files it links, and it names the command
    that regenerates them."""
    sources = sorted(set(re.findall(r"\]\((docs/[^)]+\.md)\)", bullet)))
    assert sources, f"result without a docs/ source: {bullet!r}"
    text = " ".join((ROOT / s).read_text() for s in sources)
    numbers = _numbers(bullet)
    assert numbers, bullet
    absent = [n for n in numbers if n not in text]
    assert not absent, f"{absent} of {bullet!r} are not in {sources}"
    assert "python -m " in bullet or "command.txt" in bullet, f"no command: {bullet!r}"


def test_headline_numbers_come_from_the_linked_docs_files():
    bullets = re.split(r"\n- ", _section("Headline results"))[1:]
    assert len(bullets) >= 4
    for bullet in bullets:
        _check_bullet_numbers(bullet)


def test_number_check_fails_on_a_number_the_file_lacks():
    assert _numbers("AA gets 0.81 ([docs/x.md](docs/x.md), `python -m a 4`) and 16.7x") == [
        "0.81",
        "16.7x",
    ]


def test_vectorised_herding_section_states_measured_numbers_and_links_its_site_page():
    section = _section("Vectorised herding")
    assert "herding_v0.vector_env" in section and "docs/site/vector.md" in section
    for adapter in ("gymnasium.make_vec", "herding_v0.torchrl_env", "cleanrl_ippo_vector.py"):
        assert adapter in section
    bullets = [b for b in re.split(r"\n- ", section.split("\n\nMore on")[0])[1:] if "docs/" in b]
    # first use, throughput, the contact model's fidelity, multi-herder time, tabular learners
    assert len(bullets) == 5
    for bullet in bullets:
        _check_bullet_numbers(bullet)
    assert "throughput_vector.png" in section and (ROOT / "docs" / "throughput_vector.png").exists()
    page = (ROOT / "docs" / "site" / "vector.md").read_text()
    assert page.startswith("# Vectorised herding\n") and "herding_v0.vector_env" in page


def test_vector_backend_section_states_its_measured_times_and_agreement():
    section = _section("The single-herder benchmark on the vector env")
    assert "--backend vector" in section and "BatchedTreeLearners" in section
    items = [b.split("\n\n")[0] for b in re.split(r"\n- ", section)[1:]]
    bullets = [b for b in items if "docs/" in b]
    # the whole command's time (read from its timing.json in test_readme_claims), then the
    # training times and the agreement of the backends
    assert len(bullets) == 2 and "timing.json" in bullets[0]
    _check_bullet_numbers(bullets[1])
    assert (ROOT / "docs" / "backends.png").exists()


def test_readme_keeps_no_copy_of_generated_text():
    """Tables and the env specification live in their files; the README links them."""
    assert "### Observation Space" not in README and "| index | observation" not in README
    for name in ("multi_herder.md", "throughput.md", "tasks.md", "single_herder/summary.md"):
        table_row = next(
            line
            for line in (ROOT / "docs" / name).read_text().splitlines()
            if line.startswith("|") and "---" not in line
        )
        assert table_row not in README, name
