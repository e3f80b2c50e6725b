"""Print ``name==version`` for the lower bound of every core dependency in pyproject.toml.

CI installs exactly these (``pip install -e ".[test]" $(python .ci/lowest_pins.py)``) and runs
the core suite, so a lower bound in pyproject.toml is a tested claim, not a guess. Reads the
``dependencies`` list with a regular expression (no TOML parser: tomllib needs Python 3.11) and
fails if a dependency has no ``>=`` bound.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

PYPROJECT = Path(__file__).resolve().parents[1] / "pyproject.toml"


def lowest_pins(text: str) -> list[str]:
    """``name==lower`` for each entry of the ``[project]`` table's ``dependencies`` list."""
    block = re.search(r"^dependencies = \[(.*?)^\]", text, re.M | re.S)
    if block is None:
        raise SystemExit(f"{PYPROJECT}: no dependencies = [...] list found")
    pins = []
    for entry in re.findall(r'"([^"]+)"', block.group(1)):
        bound = re.match(r"([A-Za-z0-9_.\-\[\]]+)\s*>=\s*([0-9][0-9.]*)", entry)
        if bound is None:
            raise SystemExit(f"{PYPROJECT}: dependency {entry!r} has no >= lower bound")
        pins.append(f"{bound.group(1)}=={bound.group(2)}")
    return pins


if __name__ == "__main__":
    sys.stdout.write("\n".join(lowest_pins(PYPROJECT.read_text())) + "\n")
