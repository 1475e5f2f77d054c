"""Every pluggable kind has one registry, and the CLI, the docs tables and the team specs
read it: a name registered once is offered, documented and playable everywhere."""

import re
from pathlib import Path

import pytest

from baselines import scripted
from evolution import selection
from pursuit.cli import build_parser
from pursuit.teams import resolve
from pursuit_env import BatchedPursuit, PursuitConfig
from pursuit_env.observations import OBSERVATIONS
from pursuit_env.prey import PREY_POLICIES

ROOT = Path(__file__).resolve().parent.parent


def _choices(argv_prefix, flag):
    parser = build_parser()
    sub = parser
    for name in argv_prefix:
        sub = next(a for a in sub._actions if a.__class__.__name__ == "_SubParsersAction").choices[name]
    action = next(a for a in sub._actions if flag in a.option_strings)
    return tuple(action.choices)


def _table_names(path, heading):
    """The backticked names in the first column of the table under ``heading``."""
    text = (ROOT / path).read_text()
    section = text[text.index(heading):]
    table = section[section.index("\n|"):].split("\n\n", 1)[0]
    return re.findall(r"^\| `\"?([\w-]+)\"?`", table, re.MULTILINE)


@pytest.mark.parametrize("command", [("evolve",), ("eval",), ("baseline", "train")])
def test_game_flags_offer_the_registered_prey_policies_and_observations(command):
    assert _choices(command, "--prey-policy") == tuple(PREY_POLICIES)
    assert _choices(command, "--observation") == tuple(OBSERVATIONS)


def test_prey_table_lists_every_policy():
    documented = _table_names("docs/rules.md", "## Prey policy")
    assert set(PREY_POLICIES) <= set(documented), documented


def test_every_observation_mode_is_documented_and_sized_by_its_entry():
    rules = (ROOT / "docs/rules.md").read_text()
    for name, mode in OBSERVATIONS.items():
        assert f'"{name}"' in rules, name
        cfg = PursuitConfig(observation=name)
        assert cfg.obs_dim == mode.sensor_start + cfg.n_sensor_bits * mode.copies + mode.extra
        obs = BatchedPursuit(cfg).observe(BatchedPursuit(cfg).reset(seed=0, n_worlds=2))
        assert obs.shape == (2, cfg.n_predators, cfg.obs_dim)


def test_scripted_teams_table_specs_and_warm_start_read_the_registry():
    documented = _table_names("docs/baselines.md", "| team ")
    assert set(scripted.SCRIPTED_TEAMS) <= set(documented), documented
    assert _choices(("baseline", "train"), "--warm-start") == ("none", *scripted.TEACHERS)
    cfg = PursuitConfig(grid_size=7, n_predators=4)
    obs_state = BatchedPursuit(cfg).reset(seed=0, n_worlds=2)
    obs = BatchedPursuit(cfg).observe(obs_state)
    for name in scripted.SCRIPTED_TEAMS:
        team = resolve(name, cfg)
        assert team.label == name
        assert team.policy(obs, obs_state).shape == (2, 4)


def test_the_random_spec_is_the_scripted_random_team():
    cfg = PursuitConfig(grid_size=7, n_predators=4)
    core = BatchedPursuit(cfg)
    state = core.reset(seed=3, n_worlds=5)
    obs = core.observe(state)
    a = resolve("random", cfg, seed=1).policy(obs, state)
    b = scripted.make_team("random", cfg, seed=1)(obs, state)
    assert (a == b).all()


def test_selection_methods_are_offered_and_documented():
    assert _choices(("evolve",), "--method") == selection.methods()
    table = selection.__doc__
    readme = (ROOT / "README.md").read_text()
    for name in selection.methods():
        assert f"``{name}``" in table, name
        assert name in readme, name


def test_one_curriculum_schema_for_the_ga_and_the_rl_trainers():
    from baselines import curriculum as rl
    from evolution import curriculum as ga
    from pursuit_common import stages as schema

    assert set(ga.STAGE_KEYS) <= set(schema.STAGE_KEYS)
    assert set(rl.STAGE_KEYS) <= set(schema.STAGE_KEYS)
    # Shared: the game, and the bonus per encircled step (GA fitness, MARL reward).
    assert set(ga.STAGE_KEYS) & set(rl.STAGE_KEYS) == {"game", "capture_bonus"}
    for stages in ga.CURRICULA.values():
        assert ga.check_stages(stages) == tuple(stages)
    for stages in rl.CURRICULA.values():
        assert rl.parse_curriculum([s.to_dict() for s in stages]) == stages
    # A GA stage of a file written with the key "env" reads as "game".
    old = ga.check_stages([{"generations": 3, "env": {"prey_policy": "random_ties"}}])
    assert old == ({"generations": 3, "game": {"prey_policy": "random_ties"}},)
    # Each learner refuses the other's keys by name.
    with pytest.raises(ValueError, match=r"stages\[0\] has unknown stage key\(s\) \['fraction'\]"):
        ga.check_stages([{"generations": 3, "fraction": 0.5}])
    with pytest.raises(ValueError, match=r"stages\[0\] has unknown stage key\(s\) \['generations'\]"):
        rl.parse_curriculum([{"fraction": 1, "generations": 3}])
    with pytest.raises(ValueError, match=r"stages\[0\]\.game: unknown option"):
        ga.check_stages([{"generations": 3, "game": {"grid": 5}}])


def test_a_layout_beyond_the_registered_ones_is_written_by_the_general_path():
    """Three copies of the sensor block after two leading entries: the general kernel path
    (the registered modes take the fast one) writes exactly the block, three times."""
    import numpy as np

    from pursuit_env import kernels as K
    from pursuit_env.world import view

    cfg = PursuitConfig(observation="sensors16")
    core = BatchedPursuit(cfg)
    state = core.reset(seed=4, n_worlds=3)
    block = core.observe(state)  # (3, 20, 16)
    rules = core.rules._replace(obs_copies=3, obs_start=2, obs_fast=False)
    out = np.full((3, cfg.n_predators, 2 + 3 * 16), -1.0, np.float32)
    K.observe_batch_serial(view(state), rules, out)
    for c in range(3):
        np.testing.assert_array_equal(out[..., 2 + 16 * c: 18 + 16 * c], block)
    assert (out[..., :2] == -1).all()  # the mode's own entries are left to its branch
