"""Properties of the MARL input checks: every out-of-range setting is refused by name, and
a checkpoint with any non-finite weight is refused (removing either check turns these red)."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from baselines.marl_config import MarlConfig

#: (field, a strategy of values outside its range or of the wrong type)
BAD = {
    "n_worlds": st.one_of(st.integers(max_value=0), st.integers(min_value=100_001), st.just(2.5),
                          st.just(True)),
    "seed": st.one_of(st.integers(max_value=-1), st.integers(min_value=2**32), st.just("0")),
    "lr": st.one_of(st.floats(max_value=0.0), st.floats(min_value=1.0001, allow_infinity=False),
                    st.just(math.nan), st.just(math.inf)),
    "gamma": st.one_of(st.floats(min_value=1.0001, allow_infinity=False), st.just(math.nan)),
    "epochs": st.one_of(st.integers(max_value=0), st.integers(min_value=101)),
    "buffer_frames": st.one_of(st.integers(max_value=0), st.integers(min_value=10**8 + 1)),
    "batch_frames": st.one_of(st.integers(max_value=0), st.integers(min_value=10**6 + 1)),
    "eps_start": st.one_of(st.floats(max_value=-0.0001, allow_infinity=False), st.just(math.nan)),
    "threads": st.one_of(st.integers(max_value=0), st.integers(min_value=257)),
    "hidden": st.one_of(st.just(()), st.lists(st.integers(max_value=0), min_size=1, max_size=3),
                        st.lists(st.integers(min_value=4097), min_size=1, max_size=3)),
    "reward": st.text(max_size=8).filter(lambda s: s not in ("team", "own")),
    "algo": st.text(max_size=8).filter(
        lambda s: s not in ("mappo", "ippo", "qmix", "vdn", "iql", "masac", "isac")),
}


@settings(max_examples=150, deadline=None)
@given(st.sampled_from(sorted(BAD)).flatmap(lambda f: st.tuples(st.just(f), BAD[f])))
def test_an_out_of_range_setting_is_refused_by_name(case):
    name, value = case
    with pytest.raises(ValueError, match=name):
        MarlConfig(**{name: value})


@settings(max_examples=40, deadline=None)
@given(st.integers(min_value=1, max_value=64), st.integers(min_value=0, max_value=10**6),
       st.sampled_from([math.nan, math.inf, -math.inf]), st.booleans())
def test_a_checkpoint_with_a_non_finite_weight_is_refused(n, where, bad, in_optimizer):
    torch = pytest.importorskip("torch")
    from baselines.marl_checkpoint import CheckpointError, check_checkpoint

    w = torch.zeros(n)
    ck = {"config": {}, "iteration": 1, "torch_rng": torch.get_rng_state(),
          "experiment": {"state": {"n_iters_performed": 1}, "collector": {},
                         "loss_agents": {"w": w}, "buffer_agents": None},
          "optimizers": {"agents": {"loss": {"state": {0: {"exp_avg": torch.zeros(n)}},
                                             "param_groups": [{"lr": 1e-3}]}}},
          "rows": [{}], "cost": {"wall_seconds": 1.0, "cpu_seconds": 1.0}, "world": {}}
    check_checkpoint(ck, total=3, groups=("agents",))  # the clean one passes
    target = ck["optimizers"]["agents"]["loss"]["state"][0]["exp_avg"] if in_optimizer else w
    target[where % n] = bad
    with pytest.raises(CheckpointError, match="non-finite"):
        check_checkpoint(ck, total=3, groups=("agents",))
