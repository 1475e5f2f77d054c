"""The pursuit task the BenchMARL way: its typed config and the YAML shipped in the package,
``PursuitTask.PURSUIT.get_from_yaml()``, the task registry, and BenchMARL's own
``Benchmark`` running MAPPO and IPPO on it (a tiny budget)."""

from __future__ import annotations

import os

import pytest

pytest.importorskip("benchmarl")

from baselines.marl_task import YAML, PursuitTask, TaskConfig  # noqa: E402

pytestmark = pytest.mark.marl


def test_get_from_yaml_loads_the_shipped_task():
    assert YAML.is_file()
    task = PursuitTask.PURSUIT.get_from_yaml()
    assert task.config == {"game": {}, "reward": "team", "capture_bonus": 0.0, "state": "prey_centred"}
    assert task.game().n_predators == 20


def test_task_yaml_is_checked(tmp_path):
    p = tmp_path / "t.yaml"
    p.write_text("game: {grid_size: 7, n_predators: 6}\nreward: own\n")
    task = PursuitTask.PURSUIT.get_from_yaml(str(p))
    assert task.game().shape == (7, 7) and task.config["reward"] == "own"
    for text, match in (("reward: mine\n", "task reward"), ("colour: 3\n", "unknown task config"),
                        ("game: {grid_size: -1}\n", "grid_size"), ("state: x\n", "task state")):
        p.write_text(text)
        with pytest.raises(ValueError, match=match):
            PursuitTask.PURSUIT.get_from_yaml(str(p))
    with pytest.raises(ValueError, match="capture_bonus"):
        TaskConfig(capture_bonus=float("nan"))


def test_task_is_in_benchmarls_registry():
    from benchmarl.environments import task_config_registry

    assert task_config_registry["pursuit/pursuit"] is PursuitTask.PURSUIT


@pytest.mark.slow
def test_benchmark_runs_mappo_and_ippo(tmp_path, monkeypatch):
    import torch.nn as nn
    from benchmarl.algorithms import IppoConfig, MappoConfig
    from benchmarl.benchmark import Benchmark
    from benchmarl.experiment import ExperimentConfig
    from benchmarl.models.mlp import MlpConfig

    monkeypatch.chdir(tmp_path)  # nothing may land in the working directory but save_folder
    ec = ExperimentConfig.get_from_yaml()
    ec.sampling_device = ec.train_device = "cpu"
    ec.max_n_frames = ec.on_policy_collected_frames_per_batch = 2 * 500  # one iteration
    ec.on_policy_n_envs_per_worker = 2
    ec.on_policy_n_minibatch_iters, ec.on_policy_minibatch_size = 1, 500
    ec.loggers, ec.create_json, ec.evaluation, ec.render = [], False, False, False
    ec.checkpoint_at_end = True  # the proof that each experiment ran to its end
    ec.save_folder = str(tmp_path / "runs")
    os.makedirs(ec.save_folder)
    model = MlpConfig(num_cells=[8], activation_class=nn.Tanh, layer_class=nn.Linear)
    bench = Benchmark(algorithm_configs=[MappoConfig.get_from_yaml(), IppoConfig.get_from_yaml()],
                      tasks=[PursuitTask.PURSUIT.get_from_yaml()], seeds={0},
                      experiment_config=ec, model_config=model, critic_model_config=model)
    bench.run_sequential()
    assert sorted(os.listdir(tmp_path)) == ["runs"]
    runs = sorted(os.listdir(tmp_path / "runs"))
    assert [r.split("_")[0] for r in runs] == ["ippo", "mappo"]  # one folder per experiment
    for r in runs:
        assert os.listdir(tmp_path / "runs" / r / "checkpoints") == ["checkpoint_1000.pt"]


def _docs_block(marker):
    from pathlib import Path

    text = (Path(__file__).parent.parent / "docs" / "baselines.md").read_text()
    blocks = text.split("```python\n")[1:]
    return next(b.split("```")[0] for b in blocks if marker in b)


@pytest.mark.slow
def test_docs_benchmarl_block_runs_and_leaves_the_working_directory_alone(tmp_path, monkeypatch):
    """docs/baselines.md's BenchMARL block as printed: no wandb or csv logger needed, no
    config.pkl folder left in the working directory."""
    block = _docs_block("from benchmarl.algorithms import MappoConfig")
    monkeypatch.chdir(tmp_path)
    exec(compile(block, "docs/baselines.md", "exec"), {})
    assert list(tmp_path.iterdir()) == []


def test_hydra_composes_the_task_through_the_toolkits_search_path():
    """``task=pursuit/pursuit`` in BenchMARL's own hydra config: the YAML found through the
    toolkit's search-path plugin, typed by ``TaskConfig``, and the task it names registered."""
    import benchmarl  # noqa: F401 - its runner imports it before hydra starts
    from benchmarl.hydra_config import load_task_config_from_hydra
    from hydra import compose, initialize_config_module
    from hydra.core.global_hydra import GlobalHydra

    GlobalHydra.instance().clear()
    with initialize_config_module("benchmarl.conf", version_base=None):
        cfg = compose("config", overrides=["algorithm=mappo", "task=pursuit/pursuit",
                                           "task.reward=own", "+task.game.grid_size=7"])
        with pytest.warns(UserWarning, match="TaskConfig python dataclass not found"):
            task = load_task_config_from_hydra(cfg.task, "pursuit/pursuit")
        assert task.config == {"game": {"grid_size": 7}, "reward": "own", "capture_bonus": 0.0,
                               "state": "prey_centred"}
        bad = compose("config", overrides=["algorithm=mappo", "task=pursuit/pursuit",
                                           "task.reward=mine"])
        with pytest.raises(ValueError, match="task reward"):
            load_task_config_from_hydra(bad.task, "pursuit/pursuit")
    GlobalHydra.instance().clear()


def test_the_search_path_plugin_imports_no_torch_outside_benchmarl():
    """Hydra imports every plugin at start-up: outside BenchMARL this one only adds a path."""
    import subprocess
    import sys
    from pathlib import Path

    code = ("import sys\n"
            "from hydra.core.config_search_path import ConfigSearchPath\n"
            "from hydra._internal.config_search_path_impl import ConfigSearchPathImpl\n"
            "from hydra_plugins.pursuit_toolkit.searchpath import PursuitSearchPath\n"
            "p = ConfigSearchPathImpl()\n"
            "PursuitSearchPath().manipulate_search_path(p)\n"
            "print([e.path for e in p.get_path()], 'torch' in sys.modules)\n")
    root = Path(__file__).parent.parent
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env={**os.environ, "PYTHONPATH": str(root)}).stdout
    assert out.strip() == "['pkg://baselines.conf'] False"


@pytest.mark.slow
def test_benchmarl_hydra_runner_trains_on_the_task(tmp_path):
    """``python -m benchmarl.run algorithm=mappo task=pursuit/pursuit`` with a one-iteration
    budget, no loggers: it trains and writes its checkpoint, and nothing else lands in the
    working directory."""
    import subprocess
    import sys
    from pathlib import Path

    (tmp_path / "runs").mkdir()
    root = Path(__file__).parent.parent
    e = "experiment."
    args = [f"{e}max_n_frames=1000", f"{e}on_policy_collected_frames_per_batch=1000",
            f"{e}on_policy_n_envs_per_worker=2", f"{e}on_policy_n_minibatch_iters=1",
            f"{e}on_policy_minibatch_size=500", f"{e}loggers=[]", f"{e}create_json=false",
            f"{e}evaluation=false", f"{e}render=false", f"{e}checkpoint_at_end=true",
            f"{e}save_folder={tmp_path / 'runs'}", f"{e}sampling_device=cpu",
            f"{e}train_device=cpu", "model.num_cells=[8]", "critic_model.num_cells=[8]",
            f"hydra.run.dir={tmp_path / 'hydra'}"]
    done = subprocess.run([sys.executable, "-m", "benchmarl.run", "algorithm=mappo",
                           "task=pursuit/pursuit", *args], cwd=tmp_path, capture_output=True,
                          text=True, env={**os.environ, "PYTHONPATH": str(root)}, timeout=900)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "Task: pursuit/pursuit" in done.stdout
    assert sorted(os.listdir(tmp_path)) == ["hydra", "runs"]
    (run,) = os.listdir(tmp_path / "runs")
    assert run.startswith("mappo_pursuit_")
    assert os.listdir(tmp_path / "runs" / run / "checkpoints") == ["checkpoint_1000.pt"]
