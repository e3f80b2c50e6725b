"""The documentation site's sources: a page per env module (found by pkgutil, not listed here)
showing its GIF and rendering its docstring, benchmark pages that include the committed docs/
files, tutorials whose code runs, and the internal-link checker of the built site."""

from __future__ import annotations

import importlib
import pkgutil
import re
import sys
from pathlib import Path

import imageio.v3 as iio
import pytest

import herd_marl.envs

ROOT = Path(__file__).resolve().parents[1]
SITE = ROOT / "docs" / "site"
sys.path.insert(0, str(SITE / "_ext"))
sys.path.insert(0, str(SITE))

import check_links  # noqa: E402
import herd_docs  # noqa: E402

ENV_MODULES = sorted(
    m.name for m in pkgutil.iter_modules(herd_marl.envs.__path__) if not m.name.startswith("_")
)


def _includes(page: Path) -> list[Path]:
    """The files a MyST page includes with ``{include}`` or ``{literalinclude}``."""
    text = page.read_text()
    return [
        (page.parent / p).resolve()
        for p in re.findall(r"^```\{(?:literal)?include\} (\S+)$", text, re.M)
    ]


def _images(page: Path) -> list[Path]:
    return [
        (page.parent / p).resolve() for p in re.findall(r"!\[[^\]]*\]\(([^)]+)\)", page.read_text())
    ]


def test_env_modules_are_found():
    assert {"herding_v0", "tracking_v0", "hunting_v0"} <= set(ENV_MODULES)
    assert herd_docs.env_modules() == ENV_MODULES


@pytest.mark.parametrize("name", ENV_MODULES)
def test_every_env_module_has_a_page_with_its_spec_and_gif(name):
    page = SITE / "envs" / f"{name}.md"
    assert page.exists(), f"env module {name} has no docs page docs/site/envs/{name}.md"
    assert page.read_text().startswith(f"# {name}\n")
    assert (SITE / "_generated" / "envs" / f"{name}.md").resolve() in _includes(page)
    gif = ROOT / "docs" / "envs" / f"{name}.gif"
    assert gif.resolve() in _images(page), f"{page.name} does not show {gif.name}"
    assert gif.stat().st_size < 1_000_000
    frames = iio.imread(gif, index=None)
    assert frames.shape[0] >= 10 and frames.shape[1:3] == (240, 240)
    assert f"\n{name}\n" in (SITE / "envs" / "index.md").read_text()  # in the toctree


@pytest.mark.parametrize("name", ENV_MODULES)
def test_the_generated_spec_is_the_module_docstring(name):
    doc = importlib.import_module(f"herd_marl.envs.{name}").__doc__
    spec = herd_docs.specification_markdown(doc)
    headings = re.findall(r"^(#+) (.+)$", spec, re.M)
    assert {len(h) for h, _ in headings} == {2}, headings  # the page title is the only #
    titles = [t for _, t in headings]
    for section in ("Description", "Action Space", "Observation Space", "Rewards", "Arguments"):
        assert section in titles
    # apart from the heading marks, the text is the docstring's, line for line
    strip = lambda text: re.sub(r"^#+ ", "", text, flags=re.M).strip()  # noqa: E731
    assert strip(spec) == strip(doc)


def test_spec_headings_inside_code_fences_are_left_alone():
    doc = "x_v0: summary.\n\n### A\ntext\n```\n# not a heading\n```\n#### B\n"
    assert herd_docs.specification_markdown(doc) == (
        "x_v0: summary.\n\n## A\ntext\n```\n# not a heading\n```\n### B\n"
    )


def test_every_env_has_a_clip_and_a_baseline():
    from benchmarks.env_gifs import CLIPS
    from policies.baselines import BASELINES

    assert set(CLIPS) == set(ENV_MODULES) and set(BASELINES) == set(ENV_MODULES)


BENCHMARK_FILES = {
    "single_herder": [
        "single_herder/summary.md",
        "single_herder/smallest_tree.md",
        "single_herder/validation_sweep.md",
        "single_herder_variants/summary.md",
    ],
    "multi_herder": ["multi_herder.md", "scaling.md", "scaling_replays.md"],
    "tasks": ["tasks.md"],
    "throughput": ["throughput.md"],
}
BENCHMARK_FIGURES = {
    "single_herder": [f.name for f in (ROOT / "docs" / "single_herder").glob("*.png")],
    "multi_herder": ["multi_herder.png", "scaling.png"],
    "tasks": ["tasks.png"],
    "throughput": ["throughput.png"],
}


@pytest.mark.parametrize("bench", sorted(BENCHMARK_FILES))
def test_benchmark_pages_include_the_committed_files(bench):
    page = SITE / "benchmarks" / f"{bench}.md"
    included = _includes(page)
    for name in BENCHMARK_FILES[bench]:
        assert (ROOT / "docs" / name).resolve() in included, f"{page.name} lacks {name}"
    shown = {p.name for p in _images(page)}
    assert set(BENCHMARK_FIGURES[bench]) <= shown
    for path in included + _images(page):
        assert path.exists(), path
    # no hand copy of a table row either
    for name in BENCHMARK_FILES[bench]:
        rows = [r for r in (ROOT / "docs" / name).read_text().splitlines() if r.startswith("| ")]
        assert not any(row in page.read_text() for row in rows[2:]), name


def test_learner_tutorial_is_the_only_copy_of_the_snippets():
    assert not (ROOT / "docs" / "use_with_your_learner.md").exists()
    assert (SITE / "tutorials" / "use_with_your_learner.md").exists()


def _python_blocks(page: Path) -> list[str]:
    return re.findall(r"^```python\n(.*?)^```$", page.read_text(), re.M | re.S)


@pytest.mark.parametrize("page", ["guide.md", "tutorials/train.md", "tutorials/play.md"])
def test_tutorial_code_runs(page, tmp_path, monkeypatch):
    """The tutorials' Python blocks run in order, as printed (training loops shortened)."""
    monkeypatch.chdir(tmp_path)
    blocks = _python_blocks(SITE / page)
    assert blocks
    for code in blocks:
        code = code.replace("range(2000)", "range(3)").replace("range(20)", "range(2)")
        exec(compile(code, page, "exec"), {})


def test_new_task_tutorial_reads_its_code_from_the_tested_file():
    page = SITE / "tutorials" / "new_task.md"
    assert _includes(page) == [(ROOT / "tests" / "test_new_task.py").resolve()] * 2
    text = page.read_text()
    source = (ROOT / "tests" / "test_new_task.py").read_text()
    for marker in re.findall(r':(?:start-after|end-before): "(.+)"', text):
        assert marker in source


def test_vector_page_is_in_the_toctree():
    assert "\nvector\n" in (SITE / "index.md").read_text()
    assert (SITE / "vector.md").read_text().startswith("# Vectorised herding\n")


def _site(tmp_path: Path, pages: dict[str, str]) -> Path:
    for name, body in pages.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(f"<html><body>{body}</body></html>")
    return tmp_path


def test_link_checker_accepts_good_links(tmp_path):
    site = _site(
        tmp_path,
        {
            "index.html": '<a href="a/b.html#x">b</a><a href="https://x.org/">e</a>'
            '<img src="img.png"><a href="#top" id="top">t</a>',
            "a/b.html": '<h1 id="x">b</h1><a href="../index.html">up</a>',
            "img.png": "",
        },
    )
    assert check_links.broken_links(site) == (4, [])
    assert check_links.main([str(site)]) == 0


def test_link_checker_finds_missing_files_and_anchors(tmp_path):
    site = _site(
        tmp_path,
        {"index.html": '<a href="gone.html">g</a><a href="b.html#nope">n</a>', "b.html": "b"},
    )
    checked, broken = check_links.broken_links(site)
    assert checked == 2 and len(broken) == 2
    assert "no file" in broken[0] and "no id 'nope'" in broken[1]
    assert check_links.main([str(site)]) == 1
