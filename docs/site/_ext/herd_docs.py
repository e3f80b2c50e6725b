"""Sphinx extension of the herd_marl site: env specifications from the env modules' docstrings.

Each module of ``herd_marl.envs`` is specified by its docstring, written in Markdown (a summary
line, then ``##`` or ``###`` sections: Description, Action Space, ...). When the build starts,
this extension writes every such docstring to ``_generated/envs/<module>.md`` with its headings
moved to start at ``##`` (the page's own title is the ``#``), and each env page includes that
file through MyST's ``{include}``: the specification on the site is the docstring itself, never
a copy kept by hand. Beside it, ``_generated/envs/<module>_summary.md`` is the summary table
PettingZoo's env pages open with (import, action and observation spaces, agents, state shape),
read off envs the extension builds with the module's defaults (one per action type), so the
table cannot drift from the code. ``_generated/`` is rebuilt on every build and not committed.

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

from gymnasium import spaces
from pettingzoo import ParallelEnv

import herd_marl.actions
import herd_marl.envs
import herd_marl.play
from herd_marl.registry import discover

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


def action_types() -> list[str]:
    """The names of the action types every env accepts (``action_type=...``), as
    :func:`herd_marl.actions.make_action_type` knows them."""
    return list(herd_marl.actions._ACTION_TYPES)


def _role(agent: str) -> str:
    """An agent's role, the prefix of its name (``herder`` of ``herder_0``)."""
    return agent.rpartition("_")[0] or agent


def _shape(space: spaces.Space[Any]) -> str:
    return f"`{space.shape}`"


def _values(space: spaces.Space[Any]) -> str:
    """A space's values as PettingZoo's tables give them: ``Discrete(6)``, a uniform ``Box`` by
    its repr, a Box with per-index bounds by its overall range."""
    if isinstance(space, spaces.Box):
        low, high = float(space.low.min()), float(space.high.max())
        if (space.low == low).all() and (space.high == high).all():
            return f"`{space!r}`"
        return f"[{low:g}, {high:g}] (per index: Observation Space below)"
    return f"`{space!r}`"


def _arguments(kwargs: dict[str, Any]) -> str:
    return ", ".join(f"{key}={value!r}" for key, value in kwargs.items())


def _by_action_type(cells: dict[str, str]) -> str:
    """``cell (abstract, concrete), other (continuous)``: action types grouped by equal cells."""
    groups: dict[str, list[str]] = {}
    for action_type, cell in cells.items():
        groups.setdefault(cell, []).append(f'`"{action_type}"`')
    return "; ".join(f"{cell} ({', '.join(names)})" for cell, names in groups.items())


def summary_markdown(name: str) -> str:
    """The summary table of env module ``name``, as a MyST ``list-table``: PettingZoo's rows
    (Import, Actions, Parallel API, Manual control, Agents, Agents count, Action shape, Action
    values, Observation shape, Observation values, State shape), read off the env built with
    the module's defaults and once per action type; a role that only a declared variant of the
    module's ``ENTRY`` has (hunting_v0's learnable prey) gets its own agent and observation
    rows, built with that variant's arguments."""
    registered = discover()[name]
    make = registered.module.parallel_env
    default_type = inspect.signature(make).parameters["action_type"].default
    types = [default_type, *sorted(t for t in action_types() if t != default_type)]
    envs = {t: make(action_type=t) for t in types}
    env = envs[default_type]
    if not isinstance(env, ParallelEnv):
        raise TypeError(f"{name}.parallel_env() is not a PettingZoo ParallelEnv: {type(env)}")
    agents = list(env.possible_agents)
    roles = {_role(a): a for a in agents}
    extra: dict[str, tuple[dict[str, Any], ParallelEnv]] = {}  # role -> (variant, env)
    for variant in registered.entry.variants:
        variant_env = make(**variant)
        for agent in variant_env.possible_agents:
            if _role(agent) not in roles and _role(agent) not in extra:
                extra[_role(agent)] = (dict(variant), variant_env)

    def per_role(cell: Any) -> str:
        if len(roles) == 1:
            return str(cell(env.observation_space(agents[0])))
        return "; ".join(f"{cell(env.observation_space(a))} (`{r}_*`)" for r, a in roles.items())

    kind = {
        t: "discrete" if isinstance(e.action_space(agents[0]), spaces.Discrete) else "continuous"
        for t, e in envs.items()
    }
    first = agents[0]
    rows = [
        ("Import", f"`from herd_marl.envs import {name}`"),
        ("Actions", _by_action_type({t: k.capitalize() for t, k in kind.items()})),
        ("Parallel API", f"Yes (`{name}.parallel_env()`; the AEC API: `{name}.env()`)"),
        (
            "Manual control",
            f"Yes (`python -m herd_marl.play {name}`)"
            if name in herd_marl.play.env_names()
            else "No",
        ),
        ("Agents", f"`agents= {agents}`"),
        ("Agents count", f"{len(agents)} (`{registered.entry.team_argument}`)"),
        (
            "Action shape",
            _by_action_type({t: _shape(e.action_space(first)) for t, e in envs.items()}),
        ),
        (
            "Action values",
            _by_action_type({t: _values(e.action_space(first)) for t, e in envs.items()}),
        ),
        ("Observation shape", per_role(_shape)),
        ("Observation values", per_role(_values)),
        ("State shape", f"`{env.state_space.shape}`"),
    ]
    for role, (variant, variant_env) in extra.items():
        agent = next(a for a in variant_env.possible_agents if _role(a) == role)
        with_args = f"with `{_arguments(variant)}`"
        rows += [
            (f"Agents (`{role}_*`)", f"`agents= {list(variant_env.possible_agents)}` {with_args}"),
            (f"Observation shape (`{role}_*`)", _shape(variant_env.observation_space(agent))),
            (f"Observation values (`{role}_*`)", _values(variant_env.observation_space(agent))),
        ]
    for e in (*envs.values(), *(v for _, v in extra.values())):
        e.close()
    lines = [
        # a colon fence: a backtick fence's info string may not contain backticks
        f":::{{list-table}} `{name}.parallel_env()` with its defaults "
        f'(`action_type="{default_type}"`; the rows on actions give every action type)',
        ":header-rows: 0",
        ":stub-columns: 1",
        ":widths: 1 3",
        ":class: env-summary",
        "",
    ]
    for key, value in rows:
        lines += [f"* - {key}", f"  - {value}"]
    return "\n".join([*lines, ":::", ""])


def _write_if_changed(path: Path, text: str) -> None:
    if not path.exists() or path.read_text() != text:  # unchanged files keep the cache
        path.write_text(text)


def _write_specifications(app: Sphinx) -> None:
    """``builder-inited``: write ``_generated/envs/<module>.md`` (the specification) and
    ``_generated/envs/<module>_summary.md`` (the summary table) for every env module."""
    folder = Path(app.srcdir) / GENERATED / "envs"
    folder.mkdir(parents=True, exist_ok=True)
    for name in env_modules():
        module = importlib.import_module(f"herd_marl.envs.{name}")
        if not module.__doc__:
            raise ValueError(f"herd_marl.envs.{name} has no docstring: its page would be empty")
        _write_if_changed(folder / f"{name}.md", specification_markdown(module.__doc__))
        _write_if_changed(folder / f"{name}_summary.md", summary_markdown(name))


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
