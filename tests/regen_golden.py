"""Rewrite ``tests/golden_digests.json`` from the current code: ``python -m tests.regen_golden``.

Run it only when a change of dynamics is intended (and say so in the commit): the golden
digests are what ``tests/test_every_env.py`` holds every env's trajectories to. Prints the
cases whose digest changed, was added or was dropped.
"""

from __future__ import annotations

import json
import sys

from tests._rollout import GOLDEN_PATH, GOLDEN_SEED, GOLDEN_STEPS, golden_cases, load_golden
from tests._rollout import rollout_digest as digest_of


def main() -> int:
    old = load_golden()
    new = {
        key: digest_of(module.parallel_env(**kwargs), GOLDEN_SEED, GOLDEN_STEPS)
        for key, (module, kwargs) in golden_cases().items()
    }
    for key in sorted(set(old) | set(new)):
        if old.get(key) != new.get(key):
            status = "added" if key not in old else "dropped" if key not in new else "changed"
            print(f"{status}: {key}")
    GOLDEN_PATH.write_text(json.dumps(new, indent=1, sort_keys=True) + "\n")
    print(f"wrote {len(new)} digests to {GOLDEN_PATH}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
