"""The README's environment specification is the env module's docstring, word for word."""

from pathlib import Path

import herd_marl.envs.herding_v0 as herding_v0

README = (Path(__file__).resolve().parents[1] / "README.md").read_text()


def test_readme_holds_the_herding_specification():
    assert herding_v0.__doc__.strip() in README
