"""No result depends on the batch size: for every team kind, ``run_episodes`` gives the same
per-episode metrics at every batch size, and the same call twice on one team object agrees."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from baselines import marl_policy, scripted
from evolution.network import NetworkSpec
from evolution.teams import EvolvedTeam
from pursuit_env.config import PursuitConfig
from pursuit_env.evaluate import run_episodes

GAME = PursuitConfig(grid_size=7, n_predators=5, max_cycles=8)
MODELS = Path(__file__).resolve().parents[1] / "results" / "models" / "marl"
EPISODES = 9
BATCHES = st.lists(st.sampled_from([1, 2, 3, 7, 256, 2000]), min_size=2, max_size=3)
SETTINGS = settings(max_examples=6, deadline=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture])


def _evolved(seed: int = 777) -> EvolvedTeam:
    spec = NetworkSpec(n_descriptors=20)  # ties="random": a sparse net ties often
    genomes = np.random.default_rng(1).integers(0, 2, (1, spec.genome_bits))
    return EvolvedTeam(genomes, spec, GAME, seed=seed)


def _per_episode(team, game: PursuitConfig, batch: int, seed: int) -> dict[str, np.ndarray]:
    return run_episodes(team, game, EPISODES, seed=seed, batch=batch)


def _assert_same(runs: list[dict[str, np.ndarray]]) -> None:
    for r in runs[1:]:
        for k in runs[0]:
            np.testing.assert_array_equal(r[k], runs[0][k], err_msg=k)


def _teams() -> dict[str, tuple[object, PursuitConfig]]:
    teams: dict[str, tuple[object, PursuitConfig]] = {
        name: (scripted.make_team(name, GAME, 5), GAME) for name in ("random", "greedy",
                                                                     "distributed")}
    teams["evolved"] = (_evolved(), GAME)
    for algo in ("mappo", "qmix"):
        team, game = marl_policy.load_policy(MODELS / f"{algo}_s0", None, seed=777)
        teams[algo] = (team, game.replace({"grid_size": 7, "n_predators": 5, "max_cycles": 8}))
    return teams


TEAMS = _teams()


@pytest.mark.parametrize("kind", sorted(TEAMS))
@SETTINGS
@given(batches=BATCHES, seed=st.integers(0, 2**40))
def test_every_team_kind_is_batch_size_free(kind, batches, seed):
    team, game = TEAMS[kind]
    _assert_same([_per_episode(team, game, b, seed) for b in batches])


def test_an_evolved_team_scores_identically_at_batch_256_and_2000():
    team = _evolved()
    game = GAME.replace({"max_cycles": 20})
    a = run_episodes(team, game, 300, seed=777, batch=256)
    b = run_episodes(team, game, 300, seed=777, batch=2000)
    again = run_episodes(team, game, 300, seed=777, batch=256)  # the same object, called again
    _assert_same([a, b, again])


def test_the_evolved_teams_ties_are_drawn_and_keyed_by_its_seed():
    # The draws matter (another seed plays otherwise) yet never advance the worlds' generators.
    a = run_episodes(_evolved(1), GAME, 40, seed=3)
    b = run_episodes(_evolved(2), GAME, 40, seed=3)
    assert not np.array_equal(a["team_reward"], b["team_reward"])


@pytest.mark.rl
@pytest.mark.slow
def test_an_sb3_team_is_batch_size_free():
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import PPO

    from baselines import sb3_agents
    from baselines.vec_env import PursuitVecEnv

    model = PPO("MlpPolicy", PursuitVecEnv(1, GAME, seed=0), n_steps=8, batch_size=5,
                device="cpu", seed=0)
    team = sb3_agents.team_policy(model, "ppo", seed=777)
    _assert_same([_per_episode(team, GAME, b, 11) for b in (1, 4, 2000)])
