"""Every ```python block of README.md, docs/integrations.md and docs/baselines.md runs as written.

Each block runs alone, as a script in a fresh process in an empty folder. A
block whose libraries are not installed is skipped, naming them (the extras:
``rl``, ``integrations``; AgileRL has its own venv). A block may be marked as
one that needs a GPU or a cluster with ``<!-- snippet: skip REASON -->`` on
the line before it; nothing else skips a block.
"""

from __future__ import annotations

import ast
import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ("README.md", "docs/integrations.md", "docs/baselines.md")
SKIP_MARK = re.compile(r"<!--\s*snippet:\s*skip\s+(.+?)\s*-->")
SLOW = {"ray", "torch", "stable_baselines3", "supersuit", "tianshou", "torchrl", "agilerl",
        "evolution", "benchmarl"}


def python_blocks(text: str) -> list[tuple[int, str, str | None]]:
    """``(line, code, skip reason)`` of every ```python block (line: 1-based, of the fence)."""
    lines = text.splitlines()
    out, i = [], 0
    while i < len(lines):
        if lines[i].strip() == "```python":
            start = i
            j = i + 1
            while lines[j].strip() != "```":
                j += 1
            prev = next((ln for ln in reversed(lines[:start]) if ln.strip()), "")
            m = SKIP_MARK.search(prev)
            out.append((start + 1, "\n".join(lines[start + 1 : j]) + "\n", m and m.group(1)))
            i = j
        i += 1
    return out


def imported(code: str) -> set[str]:
    """Top-level names of the modules a block imports."""
    names = set()
    for node in ast.walk(ast.parse(code)):
        if isinstance(node, ast.Import):
            names |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            names.add(node.module.split(".")[0])
    return names


def _cases() -> list:
    cases = []
    for doc in DOCS:
        for line, code, reason in python_blocks((ROOT / doc).read_text()):
            mods = imported(code)
            marks = [pytest.mark.slow] if mods & SLOW else []
            if "ray" in mods:
                marks.append(pytest.mark.ray)
            if mods & {"torch", "stable_baselines3", "supersuit"}:
                marks.append(pytest.mark.rl)
            if "benchmarl" in mods:
                marks.append(pytest.mark.marl)
            cases.append(pytest.param(code, reason, id=f"{doc}:{line}", marks=marks))
    return cases


def test_blocks_are_found_and_marks_are_rare():
    blocks = [b for d in DOCS for b in python_blocks((ROOT / d).read_text())]
    assert len(blocks) >= 10
    assert sum(reason is not None for _, _, reason in blocks) <= 1


@pytest.mark.parametrize("code, reason", _cases())
def test_python_block_runs_as_written(code, reason, tmp_path):
    if reason is not None:
        pytest.skip(f"marked: {reason}")
    missing = sorted(m for m in imported(code) if importlib.util.find_spec(m) is None)
    if missing:
        pytest.skip(f"needs {', '.join(missing)}, not installed here")
    (tmp_path / "snippet.py").write_text(code)
    env = {**os.environ, "PYTHONPATH": str(ROOT), "NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1",
           "MPLBACKEND": "Agg", "RAY_ADDRESS": ""}
    res = subprocess.run([sys.executable, "snippet.py"], cwd=tmp_path, env=env, text=True,
                         capture_output=True, timeout=900)
    assert res.returncode == 0, res.stderr[-3000:]


def test_readme_shows_both_torch_routes_beside_the_first_two_commands():
    text = (ROOT / "README.md").read_text()
    bash = re.findall(r"```bash\n(.*?)```", text, flags=re.S)
    # The first two commands: the quick start, then everything with CPU torch and the tests.
    assert bash[0].strip() == ("python3 -m venv .venv && . .venv/bin/activate && pip install -e . "
                               "&& pursuit evolve --out runs/quickstart")
    assert bash[1].strip().startswith("python3 -m venv .venv && . .venv/bin/activate && "
                                      "pip install torch==2.13.0 && pip install \"torch==2.13.0\" "
                                      "-e \".[rl,")
    # PyTorch's documented CPU-only route for an ordinary machine, right after them.
    cpu = bash[2].strip()
    assert cpu.startswith("python3 -m venv .venv && . .venv/bin/activate && pip install torch==2.13.0 "
                          "--index-url https://download.pytorch.org/whl/cpu && ")
    # The extras' command pins the CPU build itself, so no extra can swap it for another build.
    assert '"torch==2.13.0+cpu"' in cpu and cpu.count("torch==2.13.0") == 2
    extras = re.findall(r'-e "\.\[([a-z,]+)\]"', bash[1])
    assert extras and re.findall(r'-e "\.\[([a-z,]+)\]"', cpu) == extras
    assert cpu.endswith(bash[1].strip().rsplit("&& ", 1)[1])  # the same test command
