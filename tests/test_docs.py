"""The repository stands alone: the design notes every docstring, the README and the
contributor's guide cite are in it (docs/design.md), each cited section exists, and the declared
license file is there."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DESIGN = ROOT / "docs" / "design.md"
CITATION = re.compile(r'docs/design\.md\)?,? \(?"([^"]+)"')
"""``docs/design.md, "Section"``, ``docs/design.md ("Section")`` or a Markdown link to it."""


def _sources() -> list[Path]:
    files = [ROOT / "README.md", ROOT / "CONTRIBUTING.md", *sorted((ROOT / "docs").rglob("*.md"))]
    for folder in ("herd_marl", "policies", "benchmarks", "examples", "tests"):
        files += sorted((ROOT / folder).rglob("*.py"))
    return [f for f in files if f != Path(__file__).resolve()]  # this file shows the forms


def test_every_cited_design_section_exists():
    headings = {
        line.lstrip("#").strip()
        for line in DESIGN.read_text().splitlines()
        if line.startswith("## ")
    }
    cited: dict[str, list[str]] = {}
    for path in _sources():
        text = " ".join(path.read_text().split())  # citations may wrap across lines
        for section in CITATION.findall(text):
            cited.setdefault(section, []).append(path.relative_to(ROOT).as_posix())
    assert len(cited) >= 4, cited  # the README and many docstrings cite it
    missing = {s: files for s, files in cited.items() if s not in headings}
    assert not missing, f"cited sections absent from docs/design.md: {missing}"


def test_license_file_is_the_declared_mit_license():
    pyproject = (ROOT / "pyproject.toml").read_text()
    assert 'license = "MIT"' in pyproject and 'license-files = ["LICENSE"]' in pyproject
    assert (ROOT / "LICENSE").read_text().startswith("MIT License\n")
