"""Sphinx extension of the herd_marl site: env specifications from the env modules' docstrings.

Each module of ``herd_marl.envs`` is specified by its docstring, written in Markdown (a summary
line, then ``##`` or ``###`` sections: Description, Action Space, ...). When the build starts,
this extension writes every such docstring to ``_generated/envs/<module>.md`` with its headings
moved to start at ``##`` (the page's own title is the ``#``), and each env page includes that
file through MyST's ``{include}``: the specification on the site is the docstring itself, never
a copy kept by hand. ``_generated/`` is rebuilt on every build and not committed.

In the API reference (autodoc), the env modules' docstrings are replaced by a link to their
page, and the AEC factories ``env`` / ``raw_env`` (whose docstrings append the module's) keep
their first paragraph: the Markdown is rendered once, on the env page, not again as
reStructuredText.

Two more adjustments of autodoc input, both explained where they are made:

- napoleon reads the first line of an attribute's or property's docstring as ``type: text``
  when it has a colon; this repository annotates types in code and writes sentences there
  (``"States in use: the leaves."``), so those docstrings are taken as they are;
- a reference to a re-exported name (``policies.QLearner``, or ``QLearner`` inside a module
  that imports it) resolves to where the object is defined and documented
  (``policies.qlearner.QLearner``): the packages' pages list their modules, not their
  re-exports, so each object is described once;
- the docstrings of :data:`VERBATIM` are not valid reStructuredText and live in files this
  site's branch may not edit; they are shown as written (a literal block) until fixed there.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import re
from pathlib import Path
from typing import TYPE_CHECKING, Any

import herd_marl.envs

if TYPE_CHECKING:  # Sphinx is the docs extra's; the tests import this module without it
    from sphinx.application import Sphinx
    from sphinx.ext.napoleon.docstring import GoogleDocstring

GENERATED = "_generated"
_HEADING = re.compile(r"^(#{1,6}) ")
_FENCE = re.compile(r"^(```|~~~)")


VERBATIM = {
    "herd_marl.actions": "a simple table whose text runs into the column margin, and |ref - p|",
    "herd_marl.config.FlockParams": "|d| read as a substitution reference",
    "herd_marl.tasks.tracking": "an indented formula without :: (a block quote with |d_j|)",
}
"""Objects whose docstrings are shown verbatim, with what reStructuredText objects to in each
(herd_marl/actions.py, config.py and tasks/ belong to the simulation core's rewrite)."""


def env_modules() -> list[str]:
    """Names of the public env modules of ``herd_marl.envs`` (``herding_v0``, ...)."""
    return sorted(
        m.name for m in pkgutil.iter_modules(herd_marl.envs.__path__) if not m.name.startswith("_")
    )


def specification_markdown(doc: str) -> str:
    """The Markdown of an env page's specification from its module's docstring: the summary
    line as the first paragraph, headings shifted so the shallowest is ``##``."""
    lines = doc.strip().splitlines()
    in_fence = False
    levels = []
    for line in lines:
        if _FENCE.match(line):
            in_fence = not in_fence
        elif not in_fence and (m := _HEADING.match(line)):
            levels.append(len(m.group(1)))
    shift = 2 - min(levels) if levels else 0
    out = []
    in_fence = False
    for line in lines:
        if _FENCE.match(line):
            in_fence = not in_fence
        elif not in_fence and (m := _HEADING.match(line)):
            line = "#" * (len(m.group(1)) + shift) + line[len(m.group(1)) :]
        out.append(line)
    return "\n".join(out) + "\n"


def _write_specifications(app: Sphinx) -> None:
    """``builder-inited``: write ``_generated/envs/<module>.md`` for every env module."""
    folder = Path(app.srcdir) / GENERATED / "envs"
    folder.mkdir(parents=True, exist_ok=True)
    for name in env_modules():
        module = importlib.import_module(f"herd_marl.envs.{name}")
        if not module.__doc__:
            raise ValueError(f"herd_marl.envs.{name} has no docstring: its page would be empty")
        text = specification_markdown(module.__doc__)
        path = folder / f"{name}.md"
        if not path.exists() or path.read_text() != text:  # unchanged files keep the cache
            path.write_text(text)


def _env_docstrings(
    app: Sphinx, what: str, name: str, obj: Any, options: Any, lines: list[str]
) -> None:
    """``autodoc-process-docstring``: the env modules' Markdown stays on their pages."""
    prefix, _, leaf = name.rpartition(".")
    if what == "module" and prefix == "herd_marl.envs" and leaf in env_modules():
        lines[:] = [f"The ``{leaf}`` env module; its specification is :doc:`/envs/{leaf}`."]
        return
    module, _, function = prefix.rpartition(".")
    if module == "herd_marl.envs" and function in env_modules() and leaf in ("env", "raw_env"):
        first = lines.index("") if "" in lines else len(lines)
        lines[:] = [*lines[:first], "", f"Specification: :doc:`/envs/{function}`."]


def _verbatim_docstrings(
    app: Sphinx, what: str, name: str, obj: Any, options: Any, lines: list[str]
) -> None:
    """``autodoc-process-docstring`` (after napoleon): the :data:`VERBATIM` docstrings as a
    literal block of their original text."""
    if name in VERBATIM:
        text = inspect.cleandoc(obj.__doc__ or "")
        lines[:] = ["::", "", *("    " + line if line else "" for line in text.splitlines())]


def _defined_name(dotted: str) -> str | None:
    """Where the object called ``dotted`` (``policies.QLearner``, ``pkg.mod.Class.method``) is
    defined, as ``module.qualname``; None if it is not an importable class or function."""
    parts = dotted.split(".")
    for split in range(len(parts) - 1, 0, -1):
        try:
            obj: Any = importlib.import_module(".".join(parts[:split]))
        except ImportError:
            continue
        for attr in parts[split:]:
            obj = getattr(obj, attr, None)
        module = getattr(obj, "__module__", None)
        qualname = getattr(obj, "__qualname__", None)
        if isinstance(module, str) and isinstance(qualname, str):
            return f"{module}.{qualname}"
        return None
    return None


def _resolve_reexports(app: Sphinx, env: Any, node: Any, contnode: Any) -> Any:
    """``missing-reference``: retry a Python reference at the object's defining module."""
    if node.get("refdomain") != "py":
        return None
    target = node["reftarget"].lstrip("~.")
    module = node.get("py:module")
    candidates = [target, *([f"{module}.{target}"] if module else [])]
    for candidate in candidates:
        defined = _defined_name(candidate)
        if defined is None or defined == candidate:
            continue
        retry = node.deepcopy()
        retry["reftarget"] = defined
        found = env.get_domain("py").resolve_xref(
            env, node["refdoc"], app.builder, node["reftype"], defined, retry, contnode
        )
        if found is not None:
            return found
    return None


def _attribute_docstring_as_written(self: GoogleDocstring) -> list[str]:
    """Replacement of napoleon's ``_parse_attribute_docstring``: the docstring's sections are
    still parsed, but no leading ``type:`` is split off the first line."""
    from sphinx.ext.napoleon.docstring import GoogleDocstring

    return GoogleDocstring(self._dedent(self._consume_to_end()), self._config).lines()


def setup(app: Sphinx) -> dict[str, Any]:
    from sphinx.ext.napoleon.docstring import GoogleDocstring

    GoogleDocstring._parse_attribute_docstring = _attribute_docstring_as_written  # type: ignore[method-assign]
    app.connect("builder-inited", _write_specifications)
    app.connect("autodoc-process-docstring", _env_docstrings)
    app.connect("autodoc-process-docstring", _verbatim_docstrings, priority=900)
    app.connect("missing-reference", _resolve_reexports)
    return {"parallel_read_safe": True, "parallel_write_safe": True, "version": "1"}
