"""Property tests: the env against a pure-Python reference written from docs/rules.md.

The reference below (``ref_*``) is written independently of
``pursuit_env.kernels``: dicts and sets of cells, no shared code. Hypothesis
draws small worlds (5..7 cells a side, H != W allowed, up to 14 predators, 0..3
prey, ranges 1..2, both observation layouts and move orders) and action
sequences; after every step the env must agree with the reference.

Under ``move_order="index"`` the reference replays the whole step. Under
``"random"`` the order is drawn from the env's own generator, so the reference
checks what does not depend on it: each predator either stayed or made exactly
its chosen move, and, given where the predators ended, the prey moves, the
rewards, the capture status and the observations.
"""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import pursuit_env

# left, right, up, down as (d_row, d_col): actions 1..4 and the sensor order.
STEPS = [(0, -1), (0, 1), (-1, 0), (1, 0)]

FAST = settings(max_examples=50, deadline=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


# ------------------------------------------------------------------ the reference
def ref_wrap(cell, d, k, h, w):
    return ((cell[0] + STEPS[d][0] * k) % h, (cell[1] + STEPS[d][1] * k) % w)


def ref_dist(a, b, h, w):
    dr, dc = abs(a[0] - b[0]), abs(a[1] - b[1])
    return min(dr, h - dr) + min(dc, w - dc)


def ref_observation(me, predators, prey, h, w, rng, dup):
    """RULES: for left, right, up, down and k = 1..r, predator there? then prey."""
    pset, qset = set(predators), set(prey)
    pbits = [float(ref_wrap(me, d, k, h, w) in pset) for d in range(4) for k in range(1, rng + 1)]
    qbits = [float(ref_wrap(me, d, k, h, w) in qset) for d in range(4) for k in range(1, rng + 1)]
    bits = pbits + qbits
    return bits + bits if dup else bits


def ref_move_prey(predators, prey, h, w, prey_range):
    """RULES, Prey policy: each prey in index order; returns the new prey cells."""
    pset = set(predators)
    prey = list(prey)
    for m, me in enumerate(prey):
        occupied = pset | set(prey)
        seen = [ref_wrap(me, d, k, h, w) for d in range(4) for k in range(1, prey_range + 1)]
        seen = [c for c in seen if c in pset]
        candidates = [ref_wrap(me, d, 1, h, w) for d in range(4)]
        candidates = [c for c in candidates if c not in occupied] + [me]
        scores = [sum(ref_dist(c, s, h, w) for s in seen) for c in candidates]
        prey[m] = candidates[scores.index(max(scores))]  # first max = priority order
    return prey


def ref_encircled(cell, predators, h, w):
    return all(ref_wrap(cell, d, 1, h, w) in set(predators) for d in range(4))


def ref_rewards(predators, prey, actions, h, w, w_adj=1.0, w_eat=1.0):
    enc = [ref_encircled(q, predators, h, w) for q in prey]
    out = []
    for p, a in zip(predators, actions):
        beside = [m for m, q in enumerate(prey) if ref_dist(p, q, h, w) == 1]
        f1 = bool(beside)
        f2 = a == 0 and any(enc[m] for m in beside)
        out.append(w_adj * f1 + w_eat * f2)
    return out, enc


def ref_move_predators_index(predators, prey, actions, h, w):
    predators = list(predators)
    occupied = set(predators) | set(prey)
    for i, a in enumerate(actions):
        if a == 0:
            continue
        target = ref_wrap(predators[i], a - 1, 1, h, w)
        if target not in occupied:
            occupied.discard(predators[i])
            occupied.add(target)
            predators[i] = target
    return predators


# ------------------------------------------------------------------------ helpers
@st.composite
def worlds(draw):
    rng = draw(st.integers(1, 2))
    prey_rng = draw(st.integers(1, 2))
    low = 2 * max(rng, prey_rng) + 1
    h = draw(st.integers(max(low, 5), 7))
    w = draw(st.integers(max(low, 5), 7))
    n_prey = draw(st.integers(0, 3))
    n_pred = draw(st.integers(1, min(14, h * w - n_prey)))
    return dict(grid_size=(h, w), n_predators=n_pred, n_prey=n_prey, sensor_range=rng,
                prey_sensor_range=prey_rng,
                observation=draw(st.sampled_from(["paper32", "sensors16"])),
                move_order=draw(st.sampled_from(["index", "random"])),
                max_cycles=draw(st.integers(1, 12)))


def positions(env):
    p = [env.predator_positions[a] for a in env.possible_agents]
    return p, list(env.prey_positions)


def check_world(env, obs):
    """Invariants of a world, and its observations against the reference."""
    cfg = env.config
    h, w = cfg.shape
    p, q = positions(env)
    assert len(p) == cfg.n_predators and len(q) == cfg.n_prey
    assert len(set(p + q)) == len(p) + len(q), "two agents share a cell"
    assert all(0 <= r < h and 0 <= c < w for r, c in p + q)
    grid = env.world.grid[0]
    want = np.zeros((h, w), np.int8)
    for r, c in p:
        want[r, c] = 1
    for r, c in q:
        want[r, c] = 2
    np.testing.assert_array_equal(grid, want)
    state = env.state()
    np.testing.assert_array_equal(state[..., 0], want == 1)
    np.testing.assert_array_equal(state[..., 1], want == 2)
    for i, a in enumerate(env.possible_agents):
        ref = ref_observation(p[i], p, q, h, w, cfg.sensor_range, cfg.observation == "paper32")
        assert obs[a].dtype == np.float32
        assert obs[a].tolist() == ref, f"observation of {a}"


# -------------------------------------------------------------------------- tests
@FAST
@given(world=worlds(), seed=st.integers(0, 2**32), action_seed=st.integers(0, 2**32))
def test_env_matches_reference(world, seed, action_seed):
    env = pursuit_env.parallel_env(**world)
    cfg = env.config
    h, w = cfg.shape
    obs, _ = env.reset(seed=seed)
    check_world(env, obs)
    arng = np.random.default_rng(action_seed)
    team = 0.0
    captured_steps = capture_events = 0
    first = -1
    was_enc = [ref_encircled(q, positions(env)[0], h, w) for q in positions(env)[1]]
    for t in range(1, cfg.max_cycles + 1):
        p0, q0 = positions(env)
        actions = arng.integers(0, 5, cfg.n_predators).tolist()
        obs, rew, term, trunc, infos = env.step(dict(zip(env.possible_agents, actions)))
        p1, q1 = positions(env)
        # Predators: exactly the reference under index order; otherwise each one
        # stayed or made its own move.
        if cfg.move_order == "index":
            assert p1 == ref_move_predators_index(p0, q0, actions, h, w)
        else:
            for a, before, after in zip(actions, p0, p1):
                assert after == before or (a > 0 and after == ref_wrap(before, a - 1, 1, h, w))
        # Prey: the reference policy on the grid the predators left.
        assert q1 == ref_move_prey(p1, q0, h, w, cfg.prey_sensor_range)
        check_world(env, obs)
        want_rew, enc = ref_rewards(p1, q1, actions, h, w)
        assert [rew[a] for a in env.possible_agents] == want_rew
        assert set(want_rew) <= {0.0, 1.0, 2.0}
        for i, a in enumerate(env.possible_agents):
            assert infos[a]["adjacent"] == any(ref_dist(p1[i], x, h, w) == 1 for x in q1)
            assert infos[a]["encircled"] == any(enc)
        team += sum(want_rew)
        captured_steps += any(enc)
        capture_events += sum(e and not was for e, was in zip(enc, was_enc))
        was_enc = enc
        if any(enc) and first < 0:
            first = t
        m = env.episode_metrics()
        assert m == {"team_reward": team, "captured_steps": captured_steps,
                     "capture_events": capture_events, "first_capture_step": first}
        assert not any(term.values())
        assert all(v == (t == cfg.max_cycles) for v in trunc.values())
    assert env.agents == []


@st.composite
def dense_scenes(draw):
    """Explicit placements on a 5 x 5 or 5 x 6 torus, crowded so that prey get
    boxed in and ties are common."""
    h, w = 5, draw(st.integers(5, 6))
    n_prey = draw(st.integers(1, 3))
    n_pred = draw(st.integers(1, 16))
    cells = draw(st.lists(st.tuples(st.integers(0, h - 1), st.integers(0, w - 1)),
                          min_size=n_pred + n_prey, max_size=n_pred + n_prey, unique=True))
    return (h, w), cells[:n_pred], cells[n_pred:], draw(st.integers(1, 2))


@FAST
@given(scene=dense_scenes())
def test_prey_policy_matches_reference(scene):
    # All predators EAT, so only the prey move: the core's prey policy against
    # the reference on crowded random scenes.
    (h, w), p, q, prey_range = scene
    core = pursuit_env.BatchedPursuit(grid_size=(h, w), n_predators=len(p), n_prey=len(q),
                                      prey_sensor_range=prey_range, move_order="index")
    state = core.reset(seed=0, predators=p, prey=q)
    state, out = core.step(state, np.zeros((1, len(p)), np.int64))
    got = [tuple(x) for x in state.prey[0].tolist()]
    assert got == ref_move_prey(p, q, h, w, prey_range)
    want_rew, enc = ref_rewards(p, got, [0] * len(p), h, w)
    assert out.rewards[0].tolist() == want_rew
    assert out.encircled[0].tolist() == enc


@FAST
@given(scene=dense_scenes(), seed=st.integers(0, 2**16),
       weights=st.tuples(st.sampled_from([0.0, 0.5, 1.0, 3.0]), st.sampled_from([0.0, 1.0, 5.0])))
def test_rewards_with_weights_match_reference(scene, seed, weights):
    (h, w), p, q, _ = scene
    env = pursuit_env.parallel_env(grid_size=(h, w), n_predators=len(p), n_prey=len(q),
                                   move_order="index", reward_adjacent=weights[0],
                                   reward_eat=weights[1])
    env.reset(seed=seed, options={"predators": p, "prey": q})
    actions = np.random.default_rng(seed).integers(0, 5, len(p)).tolist()
    _, rew, _, _, _ = env.step(dict(zip(env.possible_agents, actions)))
    p1, q1 = positions(env)
    want, _ = ref_rewards(p1, q1, actions, h, w, *weights)
    assert [rew[a] for a in env.possible_agents] == want


@FAST
@given(scene=dense_scenes())
def test_reset_observation_matches_reference(scene):
    (h, w), p, q, _ = scene
    for observation in ("paper32", "sensors16"):
        env = pursuit_env.parallel_env(grid_size=(h, w), n_predators=len(p), n_prey=len(q),
                                       observation=observation)
        obs, _ = env.reset(options={"predators": p, "prey": q})
        check_world(env, obs)
