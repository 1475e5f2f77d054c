"""The two test sets as documented: the README's command is the fast set, CI runs it
exactly as printed and then the slow set, and the split is what pyproject.toml says."""

from __future__ import annotations

import re
from pathlib import Path

import conftest

ROOT = Path(__file__).resolve().parents[1]


def _readme_test_command() -> str:
    bash = re.findall(r"```bash\n(.*?)```", (ROOT / "README.md").read_text(), flags=re.S)
    install = next(b for b in bash if "pip install" in b and "pytest" in b)
    return install.strip().rsplit("&&", 1)[1].strip()


def test_the_default_run_is_the_fast_set():
    text = (ROOT / "pyproject.toml").read_text()
    section = text.split("[tool.pytest.ini_options]", 1)[1].split("\n[", 1)[0]
    assert 'addopts = "-m \\"not slow\\""' in section
    assert '"slow: ' in section


def test_ci_runs_the_readmes_command_then_the_slow_set():
    command = _readme_test_command()
    assert command == "pytest"
    lines = [x.strip() for x in (ROOT / ".ci" / "run").read_text().splitlines()]
    assert lines.index(command) < lines.index("pytest -m slow")


def test_the_readme_says_how_to_run_each_set_and_the_rule():
    dev = (ROOT / "README.md").read_text().split("## Development", 1)[1]
    for text in ("`pytest`", "`pytest -m slow`", '`pytest -m ""`', "over ~10 s",
                 "@pytest.mark.slow"):
        assert text in dev, text


def test_slow_cases_name_collected_tests():
    # A renamed test or a moved docs block would silently drop out of the list: every entry
    # whose file this run collected must have been collected itself.
    files = {n.split("::", 1)[0] for n in conftest.COLLECTED}
    stale = [n for n in conftest.SLOW_CASES if n.split("::", 1)[0] in files
             and n not in conftest.COLLECTED]
    assert not stale, f"tests/conftest.py SLOW_CASES names no test: {stale}"
    for nodeid in conftest.SLOW_CASES:
        assert (ROOT / nodeid.split("::", 1)[0]).is_file(), nodeid
