"""The one merge of game options (`PursuitConfig.replace`) honours the deprecated alias."""

import warnings

import pytest

from pursuit_env import PursuitConfig


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        yield


def test_replace_applies_overrides_and_keeps_the_rest():
    base = PursuitConfig(grid_size=12, max_cycles=30)
    c = base.replace({"n_predators": 8})
    assert (c.grid_size, c.max_cycles, c.n_predators) == (12, 30, 8)
    assert base.replace(None) == base


@pytest.mark.parametrize("policy", ["paper", "random_walk", "linear"])
def test_prey_ties_alias_overrides_the_base_prey(policy):
    assert PursuitConfig(prey_policy=policy).replace({"prey_ties": "random"}).prey_policy == "random_ties"
    assert PursuitConfig(prey_policy=policy).replace({"prey_ties": "priority"}).prey_policy == "paper"


def test_replace_refuses_unknown_names_by_name():
    with pytest.raises(ValueError, match="unknown option.*bogus"):
        PursuitConfig().replace({"bogus": 1})


def test_curriculum_stage_game_honours_the_alias():
    from baselines.curriculum import Stage
    stage = Stage(fraction=1.0, game={"prey_ties": "random"})
    assert stage.config(PursuitConfig(prey_policy="linear")).prey_policy == "random_ties"


def test_marl_config_honours_the_alias():
    pytest.importorskip("benchmarl")
    from baselines.marl import MarlConfig
    assert MarlConfig(game={"prey_ties": "random"}).game_config().prey_policy == "random_ties"
