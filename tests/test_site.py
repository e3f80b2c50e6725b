"""The documentation site: a page per env module (found by pkgutil, not listed here) showing its
GIF with a caption, its summary table and its docstring, benchmark pages that include the
committed docs/ files, every figure captioned, tutorials whose code runs, an architecture page
that names every module and example, and the internal-link checker.

The tests marked by the ``built_site`` fixture read the site as Sphinx builds it, once per test
session, into a temporary folder: formulas rendered as math on every env page, the summary
tables and captions in the HTML, wide tables in their scrolling container, and no wording about
how the project is run. They skip, naming the install line, without the ``docs`` extra.
"""

from __future__ import annotations

import importlib
import pkgutil
import re
import subprocess
import sys
from html.parser import HTMLParser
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


FIGURE = re.compile(r"^```\{figure\} (\S+)\n((?::[\w-]+:[^\n]*\n)*)\n?(.*?)^```$", re.M | re.S)
"""A MyST figure directive: its path, its options and its caption (the body)."""


def _images(page: Path) -> list[Path]:
    """The images a page shows, as figures (``{figure}``) or bare Markdown images."""
    text = page.read_text()
    paths = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text) + [m[0] for m in FIGURE.findall(text)]
    return [(page.parent / p).resolve() for p in paths]


def _site_pages() -> list[Path]:
    """The site's own Markdown pages (not the build, nor the generated files)."""
    skipped = {"_build", "_generated"}
    return sorted(p for p in SITE.rglob("*.md") if not skipped & set(p.relative_to(SITE).parts))


def test_env_modules_are_found():
    assert {"herding_v0", "tracking_v0", "hunting_v0"} <= set(ENV_MODULES)
    assert herd_docs.env_modules() == ENV_MODULES


@pytest.mark.parametrize("name", ENV_MODULES)
def test_every_env_module_has_a_page_with_its_spec_and_gif(name):
    page = SITE / "envs" / f"{name}.md"
    assert page.exists(), f"env module {name} has no docs page docs/site/envs/{name}.md"
    assert page.read_text().startswith(f"# {name}\n")
    generated = SITE / "_generated" / "envs"
    summary = (generated / f"{name}_summary.md").resolve()
    spec = (generated / f"{name}.md").resolve()
    includes = _includes(page)
    assert summary in includes and spec in includes
    assert includes.index(summary) < includes.index(spec)  # the table first, as PettingZoo's
    gif = ROOT / "docs" / "envs" / f"{name}.gif"
    assert gif.resolve() in _images(page), f"{page.name} does not show {gif.name}"
    assert gif.stat().st_size < 1_000_000
    frames = iio.imread(gif, index=None)
    from benchmarks.env_gifs import HEADER, SIZE  # the arena's square under the header strip

    assert frames.shape[0] >= 10 and frames.shape[1:3] == (SIZE + HEADER, SIZE)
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


@pytest.mark.parametrize("name", ENV_MODULES)
def test_the_summary_table_is_read_off_the_env(name):
    """PettingZoo's rows, each holding what the env built with its defaults reports."""
    table = herd_docs.summary_markdown(name)
    rows = dict(re.findall(r"^\* - (.+)\n  - (.+)$", table, re.M))
    keys = ["Import", "Actions", "Parallel API", "Manual control", "Agents", "Agents count"]
    keys += ["Action shape", "Action values", "Observation shape", "Observation values"]
    assert list(rows)[: len(keys) + 1] == [*keys, "State shape"]
    assert table.startswith(":::{list-table}") and table.endswith(":::\n")
    module = importlib.import_module(f"herd_marl.envs.{name}")
    env = module.parallel_env()
    agent = env.possible_agents[0]
    assert rows["Import"] == f"`from herd_marl.envs import {name}`"
    assert rows["Agents"] == f"`agents= {env.possible_agents}`"
    assert rows["Agents count"].startswith(f"{len(env.possible_agents)} (`num_")
    assert rows["Observation shape"] == f"`{env.observation_space(agent).shape}`"
    assert rows["State shape"] == f"`{env.state_space.shape}`"
    low, high = env.observation_space(agent).low.min(), env.observation_space(agent).high.max()
    assert rows["Observation values"].startswith(f"[{low:g}, {high:g}]")
    for action_type in herd_docs.action_types():
        space = module.parallel_env(action_type=action_type).action_space(agent)
        assert f"`{space!r}`" in rows["Action values"]
        assert f'`"{action_type}"`' in rows["Action values"]
    assert rows["Manual control"] == f"Yes (`python -m herd_marl.play {name}`)"
    env.close()


def test_a_role_only_a_variant_has_gets_its_own_rows():
    """hunting_v0's learnable prey are agents only with ``learnable_prey=True``."""
    from herd_marl.envs import hunting_v0

    table = herd_docs.summary_markdown("hunting_v0")
    rows = dict(re.findall(r"^\* - (.+)\n  - (.+)$", table, re.M))
    env = hunting_v0.parallel_env(learnable_prey=True, num_hunters=2, num_prey=3)
    assert rows["Observation shape (`prey_*`)"] == f"`{env.observation_space('prey_0').shape}`"
    assert "learnable_prey=True" in rows["Agents (`prey_*`)"]
    assert "prey_0" in rows["Agents (`prey_*`)"] and "prey_0" not in rows["Agents"]


def test_every_figure_has_a_caption():
    """No bare Markdown image on any page: each is a MyST figure with alt text and a caption."""
    figures = 0
    for page in _site_pages():
        text = page.read_text()
        assert not re.search(r"!\[[^\]]*\]\(", text), f"{page.name} shows an image with no caption"
        for path, options, caption in FIGURE.findall(text):
            figures += 1
            assert ":alt: " in options, f"{page.name}: {path} has no alt text"
            assert len(caption.split()) >= 5, f"{page.name}: {path} has no caption"
            assert (page.parent / path).exists(), path
    assert figures >= 19  # the env GIFs, the benchmarks' figures, the vector page's


def test_spec_headings_inside_code_fences_are_left_alone():
    doc = "x_v0: summary.\n\n### A\ntext\n```\n# not a heading\n```\n#### B\n"
    assert herd_docs.specification_markdown(doc) == (
        "x_v0: summary.\n\n## A\ntext\n```\n# not a heading\n```\n### B\n"
    )


def test_every_env_declares_its_clip_and_has_a_baseline():
    """Each env's GIF clip is its ENTRY's: keywords its parallel_env takes, a seed, a step
    limit, and an outcome text for its infos after a reset."""
    from herd_marl.registry import discover
    from policies.baselines import BASELINES

    found = discover()
    assert set(found) == set(ENV_MODULES) and set(BASELINES) == set(ENV_MODULES)
    for name, registered in found.items():
        clip = registered.entry.clip
        assert clip.kwargs and clip.max_steps >= 100, name  # a team at work, not the defaults
        _, infos = registered.parallel_env(**clip.kwargs).reset(seed=clip.seed)
        assert clip.outcome(infos), name  # the header says how the episode stands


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


def _section(text: str, heading: str) -> str:
    """The text of the ``## heading`` section of a Markdown page, up to the next ``## ``."""
    start = text.index(f"\n## {heading}\n")
    end = text.find("\n## ", start + 1)
    return text[start : end if end > 0 else len(text)]


NUMBERS = dict(enumerate("zero one two three four five six seven eight nine ten eleven".split()))


def test_the_architecture_page_names_every_module_and_example():
    """The layout is written once, on the architecture page; a module or an example it does not
    name fails here, so it cannot go stale as the README's and the design notes' copies did."""
    page = (SITE / "architecture.md").read_text()
    assert "\narchitecture\n" in (SITE / "index.md").read_text()  # in the toctree
    folders = {
        "herd_marl/": ROOT / "herd_marl",
        "policies/": ROOT / "policies",
        "benchmarks/": ROOT / "benchmarks",
        "examples/": ROOT / "examples",
    }
    missing = []
    for heading, folder in folders.items():
        section = _section(page, heading)
        for path in sorted(folder.rglob("*.py")):
            if path.name == "__init__.py" or "__pycache__" in path.parts:
                continue
            relative = path.relative_to(folder).as_posix()
            nested = path.parent != folder  # tasks/herding.py; single_herder's files by name
            named = f"`{relative}`" in section or (nested and f"`{path.name}`" in section)
            if not named:
                missing.append(f"{folder.name}/{relative}")
    assert not missing, f"docs/site/architecture.md does not name {missing}"
    count = len(list((ROOT / "examples").glob("*.py")))
    assert f"{NUMBERS[count]} short runnable scripts" in page, f"examples/ has {count} scripts"


def test_the_layout_is_written_once():
    """The design notes and the user guide point to the architecture page instead of keeping a
    file-by-file layout of their own."""
    for path in (ROOT / "docs" / "design.md", SITE / "guide.md"):
        text = path.read_text()
        assert "architecture.md" in text, path
        assert not re.search(r"^\| `herd_marl/\w+\.py` \|", text, re.M), path  # a module table
        assert not re.search(r"^herd_marl/\S+\s{2,}\S", text, re.M), path  # a file tree
    assert "herd_marl/wrappers/" not in (ROOT / "docs" / "design.md").read_text()


PROCESS_WORDING = re.compile(
    r"\b(?:the|this|an|that|which|whose|each) issues?\b|\bissue's\b|\bissues\b"
    r"|\b(?:previous|next|this|earlier|later|last|every|each|one|a) sessions?\b|\bsessions\b",
    re.I,
)
"""How the project's work is organised ("the issue's target", "the previous session"), which
pages must never speak of. "target" alone is tracking_v0's word for what is tracked, and
``PlaySession`` (or "the session" of the interactive mode) is code, so neither is forbidden."""


def test_the_process_wording_pattern():
    for text in ("Against the issue's target", "The issue that builds it", "the previous session"):
        assert PROCESS_WORDING.search(text), text
    for text in ("keep the target within 1 m", "PlaySession", "the session is paused", "targets"):
        assert not PROCESS_WORDING.search(text), text


class _Text(HTMLParser):
    """A page's prose: its text outside scripts, styles and code."""

    CODE = frozenset({"script", "style", "code", "pre", "kbd", "samp"})

    def __init__(self) -> None:
        super().__init__()
        self.inside = 0
        self.parts: list[str] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        self.inside += tag in self.CODE

    def handle_endtag(self, tag: str) -> None:
        self.inside -= tag in self.CODE and self.inside > 0

    def handle_data(self, data: str) -> None:
        if not self.inside:
            self.parts.append(data)


def _prose(html: str) -> str:
    parser = _Text()
    parser.feed(html)
    return " ".join(" ".join(parser.parts).split())


@pytest.fixture(scope="session")
def built_site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The site as Sphinx builds it (``.ci/run`` builds it again with warnings as errors), once
    per test session, into a temporary folder."""
    reason = 'the site needs the docs extra: pip install -e ".[docs]"'
    for package in ("sphinx", "myst_parser", "furo"):
        pytest.importorskip(package, reason=reason)
    out = tmp_path_factory.mktemp("site")
    command = [sys.executable, "-m", "sphinx", "-q", "-b", "html", "-d", str(out / "doctrees")]
    done = subprocess.run(
        [*command, str(SITE), str(out / "html")], capture_output=True, text=True, cwd=ROOT
    )
    assert done.returncode == 0, done.stderr[-4000:]
    return out / "html"


MATH_SPAN = re.compile(r'<span class="math notranslate nohighlight">\\\((.+?)\\\)</span>', re.S)
MATH_BLOCK = re.compile(r'<div class="math notranslate nohighlight">\s*\\\[(.+?)\\\]', re.S)


@pytest.mark.parametrize("name", ENV_MODULES)
def test_every_env_page_renders_its_formulas_as_math(built_site, name):
    html = (built_site / "envs" / f"{name}.html").read_text()
    inline, display = MATH_SPAN.findall(html), MATH_BLOCK.findall(html)
    assert len(inline) >= 20, f"{name}: {len(inline)} inline formulas"
    assert display, f"{name} shows no displayed equation"
    assert re.search(r'<script[^>]+src="[^"]*mathjax[^"]*"', html), "MathJax is not loaded"
    prose = _prose(html)
    assert "$" not in prose, "a formula was left as text: " + prose[prose.index("$") - 60 :][:120]
    # the observation table's bounds are math, not plain text
    assert re.search(r"<td><p><span class=\"math notranslate nohighlight\">\\\(-D\\\)", html)


def test_the_design_notes_render_eq_1_to_4_and_eq_8(built_site):
    html = (built_site / "design.html").read_text()
    display = MATH_BLOCK.findall(html)
    for tag in ("1", "2", "3", "4", "8"):
        assert any(rf"\tag{{{tag}}}" in eq for eq in display), f"eq. {tag} is not displayed"
    assert any(r"\frac{K_1}" in eq for eq in display)  # eq. 2 itself, not a description of it
    assert any(r"\theta" in m for m in [*MATH_SPAN.findall(html), *display])


@pytest.mark.parametrize("name", ENV_MODULES)
def test_every_env_page_opens_with_its_summary_table(built_site, name):
    html = (built_site / "envs" / f"{name}.html").read_text()
    table = re.search(r'<table class="[^"]*env-summary[^"]*".*?</table>', html, re.S)
    assert table, f"{name} has no summary table"
    assert html.index("env-summary") < html.index('id="description"')
    text = _prose(table.group(0))
    for key in ("Import", "Actions", "Parallel API", "Manual control", "Agents count"):
        assert key in text
    for key in ("Action shape", "Action values", "Observation shape", "State shape"):
        assert key in text


def test_every_image_of_the_built_site_is_a_captioned_figure(built_site):
    pages = 0
    for path in sorted(built_site.rglob("*.html")):
        html = path.read_text()
        body = html[html.find('<div class="article-container">') :]  # after the logo
        for figure in re.findall(r"<figure.*?</figure>", body, re.S):
            assert "<figcaption>" in figure, f"{path.name}: a figure without caption"
        images = len(re.findall(r'<img (?![^>]*class="toggler")', body))  # not the index's
        figures = len(re.findall(r"<figure[ >]", body))
        assert images == figures, f"{path.name}: {images} images, {figures} captioned figures"
        pages += images > 0
    assert pages >= 8


def test_wide_tables_scroll_one_line_per_cell(built_site):
    """The scaling table and the single-herder summaries sit in a ``wide-table`` container,
    whose stylesheet keeps each cell on one line inside Furo's scrolling table wrapper."""
    css = (built_site / "_static" / "herd.css").read_text()
    assert re.search(r"\.wide-table table\.docutils td \{\s*white-space: nowrap;", css)
    scaling = (built_site / "benchmarks" / "multi_herder.html").read_text()
    assert 'href="../_static/herd.css' in scaling
    container = scaling[scaling.index('class="wide-table sticky-rows') :]
    table = container[: container.index("</table>")]
    assert "aa-independent" in table and "ippo-cleanrl" in table  # the 11-column table
    single = (built_site / "benchmarks" / "single_herder.html").read_text()
    # the summaries of the published run, the vector run, the validation sweep and the variants
    assert single.count('class="wide-table sticky-first') == 4


def test_no_page_speaks_of_how_the_project_is_run(built_site):
    found = []
    for path in sorted(built_site.rglob("*.html")):
        for match in PROCESS_WORDING.finditer(_prose(path.read_text())):
            found.append(f"{path.relative_to(built_site)}: {match.group(0)!r}")
    assert not found, found
