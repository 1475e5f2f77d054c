"""The layering and self-containment rules of the code base, checked on its source.

- The packages form a fork: ``pursuit_common`` (non-game helpers) at the bottom, the
  game ``pursuit_env`` on it, ``evolution`` and ``baselines`` each on the game and
  neither importing the other, ``pursuit`` (the command and the team registry) on top.
- Outside ``pursuit_env`` nothing imports a private ``pursuit_env._*`` module.
- No numba kernel under ``evolution/`` or ``pursuit_env/`` takes more than
  ``MAX_KERNEL_ARGS`` arguments (bundles, not loose arrays), no file there is longer
  than ``MAX_FILE_LINES`` lines, and the world's fields are listed once
  (``pursuit_env.world.FIELDS``).
- The repository stands alone: no file refers to the steering folder "shared", and the
  user-facing text (README, docs) does not narrate development history.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
#: package -> the project packages it may import.
ALLOWED = {
    "pursuit_common": set(),
    "pursuit_env": {"pursuit_common"},
    "evolution": {"pursuit_common", "pursuit_env"},
    "baselines": {"pursuit_common", "pursuit_env"},
    "pursuit": {"pursuit_common", "pursuit_env", "evolution", "baselines"},
}
MAX_KERNEL_ARGS = 8
MAX_FILE_LINES = 450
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


@pytest.mark.parametrize("package", sorted(ALLOWED))
def test_packages_form_a_fork(package):
    others = set(ALLOWED) - ALLOWED[package] - {package}
    bad = [(p.relative_to(ROOT).as_posix(), name) for p in _python_files(ROOT / package)
           for name in _imports(p) if _top(name) in others]
    assert not bad, f"{package} may import only {sorted(ALLOWED[package])}: {bad}"


def _kernels(path: Path) -> list[ast.FunctionDef]:
    tree = ast.parse(path.read_text(), filename=str(path))
    return [f for f in ast.walk(tree) if isinstance(f, ast.FunctionDef)
            and any("njit" in ast.unparse(d) for d in f.decorator_list)]


@pytest.mark.parametrize("package", ["pursuit_env", "evolution"])
def test_kernels_take_bundles_not_loose_arrays(package):
    files = _python_files(ROOT / package)
    found = [f for p in files for f in _kernels(p)]
    assert len(found) > 20, "the scan finds the kernels"
    bad = [(p.relative_to(ROOT).as_posix(), f.name, len(f.args.args)) for p in files
           for f in _kernels(p) if len(f.args.args) > MAX_KERNEL_ARGS]
    assert not bad, f"kernels over {MAX_KERNEL_ARGS} arguments: {bad}"


@pytest.mark.parametrize("package", ["pursuit_env", "evolution"])
def test_files_stay_short(package):
    bad = [(p.relative_to(ROOT).as_posix(), n) for p in _python_files(ROOT / package)
           if (n := len(p.read_text().splitlines())) > MAX_FILE_LINES]
    assert not bad, f"files over {MAX_FILE_LINES} lines: {bad}"


def test_the_world_schema_builds_record_checks_and_kernel_bundle():
    import dataclasses

    import numpy as np

    from pursuit_env import PursuitConfig, validate, world
    from pursuit_env.core import BatchedPursuit, WorldState

    assert tuple(f.name for f in dataclasses.fields(WorldState)) == world.NAMES
    assert world.World._fields == world.NAMES
    state = BatchedPursuit(PursuitConfig()).reset(seed=0, n_worlds=3)
    kernel_view = world.view(state)
    assert kernel_view.grid.shape == (3, 100)
    fresh = world.new_world(2, 20, 1, 100)  # the compiled allocator the GA's scratch uses
    for f, arr in zip(world.FIELDS, fresh):
        assert arr.dtype == np.dtype(f.dtype), f.name
    validate.check_fields(state, PursuitConfig())
    # Written once: no other module builds a world field by field (keyword arguments,
    # string literals or positional arguments naming more than half the fields).
    names = set(world.NAMES)
    bad = []
    for folder in ("pursuit_env", "evolution", "baselines", "pursuit"):
        for p in _python_files(ROOT / folder):
            if p.name == "world.py":
                continue
            for node in ast.walk(ast.parse(p.read_text())):
                spelled = set()
                if isinstance(node, ast.Call):
                    spelled = {k.arg for k in node.keywords} & names
                    fn = ast.unparse(node.func)
                    if fn.endswith(("World", "WorldState")) and len(node.args) > len(names) // 2:
                        spelled = names
                elif isinstance(node, ast.Tuple | ast.List | ast.Dict | ast.Set):
                    items = node.keys if isinstance(node, ast.Dict) else node.elts
                    spelled = {c.value for c in items if isinstance(c, ast.Constant)} & names
                if len(spelled) > len(names) // 2:
                    bad.append((p.relative_to(ROOT).as_posix(), node.lineno))
    assert not bad, f"the world's fields spelled out outside pursuit_env/world.py: {bad}"


def test_nothing_outside_pursuit_env_imports_its_private_modules():
    files = [p for folder in ("pursuit_common", "evolution", "baselines", "pursuit", "tests", "benchmarks",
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


#: Phrases that narrate how the software was developed rather than say what it does
#: (history belongs in CHANGELOG.md).
HISTORY = re.compile("|".join([
    r"\bsession\b", r"\bcalibration\b", r"\bearlier (run|runs|version|kernels)\b",
    r"\bformer (default|version|kernels)\b", r"\bprevious (kernels|default|version|run)\b",
    r"\bslower kernels\b", r"\b\d+-minute target\b", r"\bthis (2-core )?machine\b",
    r"\bthe issue\b", r"\bused to\b", r"\bno longer\b", r"\bthe old option\b",
    r"\bwas (re)?run (again|before)\b", r"\bround[2-8]\.(md|jsonl|png)\b",
]), re.IGNORECASE)


def _user_docs() -> list[Path]:
    return [ROOT / "README.md", ROOT / "results" / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]


def test_readme_and_docs_do_not_narrate_development():
    bad = [(p.relative_to(ROOT).as_posix(), m.group(0)) for p in _user_docs()
           for m in HISTORY.finditer(p.read_text())]
    assert not bad, bad


def test_the_history_guard_catches_history():
    for text in ("an earlier run with slower kernels took 95 min", "the former default",
                 "95 min with the previous kernels", "59.8 min against the 60-minute target",
                 "on this 2-core machine", "see docs/study/round5.md"):
        assert HISTORY.search(text), text
    assert not HISTORY.search("a 2-core machine runs the sweep in 61 min")


def test_docs_links_point_at_existing_files():
    link = re.compile(r"\]\(([^)#\s]+)(#[^)]*)?\)")
    bad = []
    for p in _user_docs():
        for target, _ in link.findall(p.read_text()):
            if "://" in target or target.startswith("mailto:"):
                continue
            if not (p.parent / target).exists():
                bad.append((p.relative_to(ROOT).as_posix(), target))
    assert not bad, f"links to missing files: {bad}"
