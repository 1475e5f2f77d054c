"""The MARL algorithm registry: one file per algorithm, read by the CLI, the config and
the model files; the trainer uses BenchMARL's public API only."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from baselines import marl_algorithms
from baselines.marl_algorithms import ALGOS, REGISTRY, MarlAlgorithm, Setting

ROOT = Path(__file__).parent.parent


def test_every_file_is_one_registered_algorithm():
    files = sorted(p.stem for p in (ROOT / "baselines" / "marl_algorithms").glob("*.py")
                   if not p.stem.startswith("_"))
    assert sorted(ALGOS) == files
    assert set(ALGOS) >= {"mappo", "ippo", "qmix", "vdn", "iql", "masac", "isac"}
    assert ALGOS[:3] == ("mappo", "ippo", "qmix")  # the CLI lists them in the files' order


def test_the_registry_needs_neither_torch_nor_benchmarl():
    code = ("import sys; import baselines.marl_algorithms, baselines.marl_policy; "
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('torch', 'benchmarl')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT,
                         check=True)
    assert out.stdout.strip() == "[]"


def test_cli_offers_every_algorithm():
    from pursuit.cli import build_parser

    p = build_parser()
    for name in ALGOS:
        args = p.parse_args(["baseline", "train", name, "--out", "x"])
        assert args.algo == name
    from baselines.marl_policy import ALGOS as SIDECAR_ALGOS

    assert SIDECAR_ALGOS == ALGOS


def test_settings_are_checked_by_name():
    algo = MarlAlgorithm(name="x", title="t", benchmarl_config="VdnConfig", on_policy=False,
                         act="argmax", agent_steps=1, settings={"width": Setting(8, 1, 64, integer=True)})
    assert algo.options({}) == {"width": 8}
    assert algo.options({"width": 16}) == {"width": 16}
    with pytest.raises(ValueError, match=r"width must be an integer in \[1, 64\], got 0"):
        algo.options({"width": 0})
    with pytest.raises(ValueError, match="unknown key"):
        algo.options({"depth": 2})
    with pytest.raises(ValueError, match="algo must be one of"):
        marl_algorithms.get("maddpg")


@pytest.mark.marl
def test_each_algorithm_names_a_discrete_benchmarl_config():
    pytest.importorskip("benchmarl")
    import benchmarl.algorithms as algorithms

    for algo in REGISTRY.values():
        cls = getattr(algorithms, algo.benchmarl_config)
        assert cls.supports_discrete_actions(), algo.name
        assert cls.on_policy() == algo.on_policy, algo.name


@pytest.mark.marl
def test_an_algorithm_setting_reaches_benchmarl_and_is_refused_out_of_range(tmp_path, capsys):
    pytest.importorskip("benchmarl")
    from baselines.marl import MarlConfig
    from pursuit.cli import main

    cfg = MarlConfig(algo="qmix", options={"mixing_embed_dim": 7})
    assert cfg.algorithm.algorithm_config(cfg).mixing_embed_dim == 7
    assert main(["baseline", "train", "qmix", "--out", str(tmp_path / "q"),
                 "--set", "mixing_embed_dim=0"]) == 2
    err = capsys.readouterr().err
    assert "mixing_embed_dim must be an integer in [1, 4096]" in err
    assert main(["baseline", "train", "mappo", "--out", str(tmp_path / "q"),
                 "--set", "mixing_embed_dim=8"]) == 2
    assert "unknown key 'mixing_embed_dim' for mappo" in capsys.readouterr().err
    assert not (tmp_path / "q").exists()


def test_no_benchmarl_private_method_is_called():
    """The trainer runs through Experiment.run() and callbacks; BenchMARL's private loop
    pieces (the next release may change them) are never touched."""
    private = re.compile(r"\._(collection_loop|get_excluded_keys|optimizer_loop|evaluation_loop|"
                         r"save_experiment|load_experiment|setup\w*|on_\w+)\b")
    files = [*(ROOT / "baselines").glob("marl*.py"), *(ROOT / "baselines" / "marl_algorithms").glob("*.py")]
    for f in files:
        hits = private.findall(f.read_text())
        assert not hits, (f.name, hits)
