"""``pursuit experiment table4-mean``: Table 4's configurations with a 10-episode mean fitness."""

import json

from evolution.experiments.configs import EXPERIMENTS, MEAN_EPISODES
from evolution.trainer import EvolveConfig
from pursuit.cli import main as pursuit


def test_table4_mean_is_table4_with_mean_fitness(tmp_path):
    assert [s.name for s in EXPERIMENTS["table4-mean"]] == [s.name for s in EXPERIMENTS["table4"]]
    out = tmp_path / "sweep"
    assert pursuit(["experiment", "table4-mean", "--runs", "1", "--generations", "3", "--out",
                    str(out), "--workers", "1", "--configs", "2d_cp0.6_mp0.03",
                    "--no-progress", "--no-analysis"]) == 0
    base = json.loads((out / "sweep.json").read_text())["base"]
    assert base["episodes_per_generation"] == MEAN_EPISODES == 10
    # everything else is the project's single-stage default, as for table4
    default = EvolveConfig().to_dict()
    assert {k: v for k, v in base.items() if k != "episodes_per_generation"} == \
        {k: v for k, v in default.items() if k != "episodes_per_generation"}
    plain = tmp_path / "plain"
    assert pursuit(["experiment", "table4", "--runs", "1", "--generations", "3", "--out",
                    str(plain), "--workers", "1", "--configs", "2d_cp0.6_mp0.03",
                    "--no-progress", "--no-analysis"]) == 0
    assert json.loads((plain / "sweep.json").read_text())["base"]["episodes_per_generation"] == 1
