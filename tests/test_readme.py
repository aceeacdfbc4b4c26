"""The README's set-up commands are the ones CI runs and the ones that exist."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).parent.parent


def _setup_commands() -> list[str]:
    text = (ROOT / "README.md").read_text()
    section = text.split("## Set-up", 1)[1].split("\n## ", 1)[0]
    return re.findall(r"^    (python3 -m venv .+)$", section, flags=re.M)


def test_readme_has_exactly_two_setup_commands():
    assert len(_setup_commands()) == 2


def test_ci_runs_the_readme_test_command():
    test_command = [c for c in _setup_commands() if "pytest" in c]
    assert len(test_command) == 1
    assert test_command[0] in (ROOT / ".ci" / "run").read_text()


def test_the_example_scenario_of_the_docs_is_valid():
    from cosim.loop.scenario import parse

    text = (ROOT / "docs" / "scenarios.md").read_text()
    example = text.split("## Scenario files", 1)[1].split("```toml", 1)[1].split("```", 1)[0]
    scenario = parse(example, "docs/scenarios.md example")
    assert scenario.name == "my_case" and len(scenario.obstacles) == 2
    assert scenario.start is not None and scenario.controller.kind == "heol"
