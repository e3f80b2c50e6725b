"""Sphinx configuration of the herd_marl documentation site.

Build (from the repository root, after ``pip install -e ".[docs]"``)::

    sphinx-build -W --keep-going -b html docs/site docs/site/_build/html
    python docs/site/check_links.py docs/site/_build/html

Why Sphinx + MyST-parser + autodoc + Furo: it is what PettingZoo's own site uses, so users of
PettingZoo-style envs find the same layout; the pages stay Markdown (MyST), so the committed
docs/*.md tables, written by the benchmarks, are included as they are; autodoc reads the
docstrings the code already has (Google style, through napoleon); and Sphinx can fail the build
on any warning, including every unresolved cross-reference (``nitpicky``). MkDocs Material with
mkdocstrings would do the Markdown as well, but its API pages and strict mode check less.

No page copies a docstring or a table: the env pages render their module's docstring
(``_ext/herd_docs.py``), the benchmark pages include the files under docs/.
"""

from __future__ import annotations

import sys
from pathlib import Path

SITE = Path(__file__).resolve().parent
ROOT = SITE.parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(SITE / "_ext"))

import herd_marl  # noqa: E402  (after the path is set)

project = "herd_marl"
author = "herd_marl developers"
copyright = "herd_marl developers, MIT license"
release = version = herd_marl.__version__

extensions = [
    "myst_parser",
    # formulas: MyST's dollarmath turns $...$ and $$...$$ into math nodes, which MathJax renders
    # (named here although Sphinx loads it by default, so that the choice is visible); the
    # sphinx-mathjax-offline package ships MathJax 3 into _static, so a built site renders its
    # formulas without a network (a local build, a machine behind a firewall)
    "sphinx.ext.mathjax",
    "sphinx-mathjax-offline",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.napoleon",
    "herd_docs",
]
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
exclude_patterns = ["_build", "_generated", "check_links.py"]
root_doc = "index"

myst_enable_extensions = ["colon_fence", "dollarmath"]
myst_heading_anchors = 4
"""Markdown headings down to ``####`` get anchors, so ``[x](page.md#heading)`` links resolve."""

# every cross-reference must resolve; only names of other packages (no network for their
# inventories) are exempt
nitpicky = True
nitpick_ignore_regex = [
    (
        r"py:.*",
        r"(numpy|np|numpy\.typing|gymnasium|pettingzoo|matplotlib|pymunk|numba|sklearn|torch"
        r"|tensordict|torchrl|benchmarl|ray|supersuit|PIL|imageio|collections|typing|pathlib|os"
        r"|random"
        r"|dataclasses|abc|enum|concurrent|types|csv|io|argparse)(\..*)?",
    ),
    (r"py:.*", r"(numbers|inspect|functools|itertools|math|json|re|warnings)(\..*)?"),
    # aliases and type variables of annotations, generic parameters of PettingZoo's classes
    (r"py:.*", r"(.*\.)?(NDArray|FloatArray|IntArray|BoolArray|Frame|EnvPolicy|ArrayLike|T)"),
    (r"py:.*", r"(ObsType|ActType|AgentID)"),
    # torchrl's and BenchMARL's classes in annotations, by their short names
    (r"py:class", r"(EnvBase|Composite|Transform|TaskClass)"),
    # an instance attribute (set in __init__), which autodoc cannot see
    ("py:attr", r"World\.escapes"),
    # private names are not documented by design; docstrings may still point to them
    (r"py:.*", r"(.*\.)?_\w+(\..*)?"),
]

templates_path = ["_templates"]  # packages list their submodules; modules document members
autosummary_generate = True
autodoc_default_options = {"members": True, "undoc-members": True, "show-inheritance": True}
autodoc_inherit_docstrings = False  # a method without a docstring does not get PettingZoo's
# the torch, torchrl and benchmarl extras: needed only to run
autodoc_mock_imports = ["torch", "torchrl", "tensordict", "benchmarl"]
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_typehints_format = "short"
napoleon_google_docstring = True
napoleon_numpy_docstring = False
napoleon_use_ivar = True  # "Attributes:" as fields, not second descriptions of the members
default_role = "code"  # single backticks in docstrings are code, as in the Markdown pages
highlight_language = "text"

html_theme = "furo"
html_title = "herd_marl"
html_static_path = ["_static"]
html_css_files = ["herd.css"]
"""The site's styles (_static/herd.css): wide benchmark tables scroll sideways, a line per cell."""
