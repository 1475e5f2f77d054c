"""The layering and self-containment rules of the code base, checked on its source.

- The packages form a fork: ``pursuit_common`` (non-game helpers) at the bottom, the
  game ``pursuit_env`` on it, ``evolution`` and ``baselines`` each on the game and
  neither importing the other, ``pursuit`` (the command and the team registry) on top.
- Outside ``pursuit_env`` nothing imports a private ``pursuit_env._*`` module.
- No numba kernel in any package (``SIZED``) takes more than ``MAX_KERNEL_ARGS``
  arguments (bundles, not loose arrays), no Python file there is longer than
  ``MAX_FILE_LINES`` lines, and the world's fields are listed once
  (``pursuit_env.world.FIELDS``).
- No two modules import each other, directly or round a loop (imports inside
  functions included): each module stands above what it imports.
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
    # hydra's plugins (BenchMARL's runner reaches the task): the task's package alone.
    "hydra_plugins": {"baselines"},
}
MAX_KERNEL_ARGS = 8
MAX_FILE_LINES = 450
#: Every folder of Python code the size rules hold for.
SIZED = ("pursuit_common", "pursuit_env", "evolution", "baselines", "pursuit", "scripts",
         "benchmarks", "hydra_plugins")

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


def test_the_kernel_scan_finds_the_kernels():
    found = {package: len([f for p in _python_files(ROOT / package) for f in _kernels(p)])
             for package in SIZED}
    assert found["pursuit_env"] > 20 and found["evolution"] > 20 and found["baselines"] > 5, found


@pytest.mark.parametrize("package", SIZED)
def test_kernels_take_bundles_not_loose_arrays(package):
    files = _python_files(ROOT / package)
    bad = [(p.relative_to(ROOT).as_posix(), f.name, len(f.args.args)) for p in files
           for f in _kernels(p) if len(f.args.args) > MAX_KERNEL_ARGS]
    assert not bad, f"kernels over {MAX_KERNEL_ARGS} arguments: {bad}"


@pytest.mark.parametrize("package", SIZED)
def test_files_stay_short(package):
    bad = [(name, n) for p in _python_files(ROOT / package)
           if (n := len(p.read_text().splitlines())) > MAX_FILE_LINES
           for name in [p.relative_to(ROOT).as_posix()]]
    assert not bad, f"files over {MAX_FILE_LINES} lines: {bad}"


def test_the_size_scans_catch_a_long_file_and_a_wide_kernel(tmp_path):
    (tmp_path / "wide.py").write_text("from numba import njit\n\n\n@njit(cache=True)\n"
                                      "def k(a, b, c, d, e, f, g, h, i):\n    return a\n"
                                      + "\n" * MAX_FILE_LINES)
    [kernel] = _kernels(tmp_path / "wide.py")
    assert len(kernel.args.args) > MAX_KERNEL_ARGS
    assert len((tmp_path / "wide.py").read_text().splitlines()) > MAX_FILE_LINES


def _module_of(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _import_graph() -> dict[str, set[str]]:
    """module -> the project modules it imports (anywhere in the file); an import of a
    package's name (``from evolution import files``) counts as the module it names.
    A package's ``__init__`` is its face (it hands its modules' names on), so edges
    into or out of one are left out, as a reader of the code sees them."""
    files = [p for package in ALLOWED for p in _python_files(ROOT / package)]
    modules = {_module_of(p): p for p in files}
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        if path.name == "__init__.py":
            continue
        edges = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                targets = [f"{node.module}.{a.name}" for a in node.names] + [node.module]
            else:
                continue
            for t in targets:
                if t in modules and modules[t].name != "__init__.py" and t != name:
                    edges.add(t)
        graph[name] = edges
    return graph


def _circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected groups of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                group.append(w)
                if w == v:
                    break
            if len(group) > 1:
                out.append(sorted(group))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_import_circle():
    graph = _import_graph()
    assert "evolution.files" in graph["evolution.trainer"], "the scan reads imports"
    assert not _circles(graph), _circles(graph)


def test_pursuit_evolves_arguments_run_one_way():
    """``pursuit evolve``'s arguments go commands -> cli_checks -> run: argv becomes the
    config in ``cli_checks`` (which reads a saved run through ``files`` alone), and the run
    (its folder, trainer, loop) takes the finished config, knowing no parsed arguments."""
    graph = _import_graph()
    assert {"evolution.cli_checks", "evolution.run"} <= graph["evolution.commands"]
    assert "evolution.files" in graph["evolution.cli_checks"]
    assert not {"evolution.run", "evolution.runfolder", "evolution.trainer"} & \
        graph["evolution.cli_checks"]
    for module in ("run", "runfolder", "trainer", "loop", "files", "teams", "artifacts"):
        path = ROOT / "evolution" / f"{module}.py"
        bad = [n for n in _imports(path) if n == "argparse"
               or n.startswith(("evolution.cli_checks", "evolution.commands"))]
        assert not bad, f"evolution/{module}.py reads parsed arguments: {bad}"


def test_the_circle_scan_finds_a_circle():
    assert _circles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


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
