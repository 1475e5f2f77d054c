"""The layering and self-containment rules of the code base, checked on its source.

- Dependencies go one way: ``pursuit_env`` <- ``evolution`` <- ``baselines`` <-
  ``pursuit`` (the command and the team registry).
- Outside ``pursuit_env`` nothing imports a private ``pursuit_env._*`` module.
- The repository stands alone: no file refers to the steering folder "shared", and the
  user-facing text (README, docs) does not narrate development history.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
LAYERS = ("pursuit_env", "evolution", "baselines", "pursuit")  # each may import only earlier ones
SKIP_DIRS = {".git", ".venv", ".venv-ci", "__pycache__", "runs", "sweeps", ".hypothesis",
             ".pytest_cache", ".ruff_cache", "build", "dist"}


def _python_files(folder: Path) -> list[Path]:
    return sorted(p for p in folder.rglob("*.py") if not SKIP_DIRS & set(p.parts))


def _imports(path: Path) -> list[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    names = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.append(node.module)
            names += [f"{node.module}.{a.name}" for a in node.names]
    return names


def _top(name: str) -> str:
    return name.split(".", 1)[0]


@pytest.mark.parametrize("layer", LAYERS)
def test_dependencies_point_down_the_layers(layer):
    higher = set(LAYERS[LAYERS.index(layer) + 1:])
    bad = [(p.relative_to(ROOT).as_posix(), name) for p in _python_files(ROOT / layer)
           for name in _imports(p) if _top(name) in higher]
    assert not bad, f"{layer} must not import {sorted(higher)}: {bad}"


def test_nothing_outside_pursuit_env_imports_its_private_modules():
    files = [p for folder in ("evolution", "baselines", "pursuit", "tests", "benchmarks",
                              "scripts", "examples") for p in _python_files(ROOT / folder)]
    private = re.compile(r"^pursuit_env\._")
    bad = [(p.relative_to(ROOT).as_posix(), name) for p in files for name in _imports(p)
           if private.match(name)]
    assert not bad, bad


def _text_files() -> list[Path]:
    out = []
    for p in ROOT.rglob("*"):
        if SKIP_DIRS & set(p.relative_to(ROOT).parts) or not p.is_file() or any(
                x.endswith(".egg-info") for x in p.parts):
            continue
        if p.suffix.lower() in {".png", ".gif", ".npz", ".zip", ".pyc", ".nbi", ".nbc"}:
            continue
        out.append(p)
    return out


def test_no_file_refers_to_a_shared_folder():
    needle = "shared" + "/"  # spelled so that this file does not match itself
    bad = []
    for p in _text_files():
        try:
            text = p.read_text(errors="ignore")
        except OSError:
            continue
        if needle in text:
            bad.append(p.relative_to(ROOT).as_posix())
    assert not bad, f"files citing {needle}: {bad}"


def test_readme_and_docs_do_not_narrate_development():
    words = re.compile(r"\b(session|calibration)\b", re.IGNORECASE)
    docs = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
    bad = [(p.relative_to(ROOT).as_posix(), m.group(0)) for p in docs
           for m in [words.search(p.read_text())] if m]
    assert not bad, bad
