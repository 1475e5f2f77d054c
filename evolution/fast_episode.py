"""The class-evaluation episode of the common game, on a state laid out for it.

:func:`evolution.episodes.episode_world` plays any game on the game's own step
function (``pursuit_env.kernels.step_world``). When every robot of a world runs one
network and the world has one prey (the GA's class evaluation of the default game
and most others), :func:`fast_episode` plays the same episode on a leaner state:

- each predator's flat cell (``pc``) and, per cell, the robot on it (``who``), where
  the general step keeps ``(row, col)`` pairs and recomputes the flat cell at every
  read;
- the rewards from the prey's four neighbours: a robot is adjacent to the prey
  exactly when it stands on one of them (the torus' sides are at least 3), so the
  four cells name the (at most four) rewarded robots, where the general step
  measures every robot's torus distance to every prey;
- the tie draw without a branch: the draw is computed for every decision and kept,
  with the generator's advance, only where outputs tie (a tie is a coin flip to the
  branch predictor).

The prey moves by the game's own :func:`pursuit_env.prey.move_prey` on the same
grid. Every random draw is made in the same order from the same generator, every
reward is summed in the same order, so the results equal the general path's bit for
bit (``tests/test_fast_episode.py`` checks episode for episode over random games).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from evolution.decision import MASK_BITS, TIE_COUNT, TIE_OUTPUT, cache_key, game_key_bits
from evolution.plan import build_plan, plan_mask, plan_net
from pursuit_env import kernels as G
from pursuit_env.rng import GOLDEN, mix


@njit(cache=True, inline="always")
def store_episode(b, w, adjacent, out):  # noqa: ANN001, ANN201
    """Write world ``b``'s finished episode (played in the one-world scratch ``w``) into
    ``out`` (``evolution.episodes.Episodes``); ``adjacent`` is its adjacent robot-steps."""
    out.team_reward[b] = w.team_reward[0]
    out.captured_steps[b] = w.captured_steps[0]
    out.capture_events[b] = w.capture_events[0]
    out.first_capture[b] = w.first_capture[0]
    out.adjacent_steps[b] = adjacent


@njit(cache=True, inline="always")
def fast_applies(rules) -> bool:  # noqa: ANN001
    """The game :func:`fast_episode` plays: one prey on a torus whose sides are >= 3."""
    return (rules.n_prey == 1 and rules.width >= 3
            and rules.rc.shape[0] >= 3 * rules.width)


@njit(cache=True, inline="always")
def _pick_all(n, frozen, masks, actions, state, random_ties):  # noqa: ANN001, ANN202
    """The actions from the tie masks, in robot order (frozen robots EAT); the
    generator's state after the draws (``state``: before them).

    ``pick``'s draw, branch-free: the generator's next value is computed for every
    decision, and the state advances and the value is used only where there is a real
    tie, so the same draws are consumed as by ``evolution.decision.pick``.
    """
    for i in range(n):
        um = np.uint64(masks[i])  # unsigned: no wrap-around code
        n_tied = TIE_COUNT[um]
        z = state + GOLDEN
        j = np.int64(((mix(z) >> np.uint64(32)) * np.uint64(n_tied)) >> np.uint64(32))
        tied = random_ties and n_tied > 1 and not frozen[i]
        state = z if tied else state
        a = TIE_OUTPUT[um, np.uint64(j if tied else 0)]
        actions[i] = 0 if frozen[i] else a
    return state


@njit(cache=True, inline="always")
def _masks(n, frozen, cache, wbits, s, net, nets, act) -> None:  # noqa: ANN001
    """Each robot's tie mask into ``s.entries`` through action cache ``cache`` (keys of
    ``wbits`` bits); a code the cache lacks gets its forward pass on network ``net``'s
    plan (built at its first miss) and is cached (frozen robots: none)."""
    codes, masks = s.codes, s.entries
    for i in range(n):  # independent loads that overlap
        masks[i] = cache[cache_key(codes[i], wbits)[0]]
    for i in range(n):
        code = codes[i]
        slot, tag = cache_key(code, wbits)
        if (masks[i] >> MASK_BITS) == tag:
            masks[i] &= (1 << MASK_BITS) - 1
        elif frozen[i]:
            masks[i] = 1  # never used: a frozen robot EATs
        else:
            entry = np.int64(cache[slot])  # a robot before may have filled it
            if (entry >> MASK_BITS) != tag:
                if plan_net(s.plan) != net:
                    build_plan(net, nets, act, s.plan, s.memo)
                entry = (tag << MASK_BITS) | plan_mask(code, s.plan, act, s.memo)
                cache[slot] = entry
            masks[i] = entry & ((1 << MASK_BITS) - 1)


@njit(cache=True, inline="always")
def _move(n, w, actions, rules, s, state) -> None:  # noqa: ANN001
    """The predators' moves in a fresh random (or index) order; blocked moves stay.

    ``state`` is the world's generator state after the tie draws: the shuffle's draws
    (``pursuit_env.rng.randint``'s, in the same order) advance it in a register, and
    it is written back once (in ``w.rng`` it would be reloaded after every swap's
    stores, which may alias it).
    """
    order, pc, who, g = s.game.order, s.pc, s.who, w.grid
    for i in range(n):
        order[i] = i
    if rules.random_order:
        for i in range(n - 1, 0, -1):
            state += GOLDEN
            j = np.int64(((mix(state) >> np.uint64(32)) * np.uint64(i + 1)) >> np.uint64(32))
            tmp = order[i]
            order[i] = order[j]
            order[j] = tmp
    w.rng[0] = state
    for k in range(n):
        i = np.uint64(order[k])
        x = np.uint64(pc[i])
        y = np.uint64(rules.target[x, np.uint64(actions[i])])
        z = y if g[0, y] == G.EMPTY else x
        g[0, x] = G.EMPTY
        g[0, z] = G.PREDATOR
        pc[i] = z
        who[z] = i


@njit(cache=True, inline="always")
def _score(b, w, actions, rules, s, out, encircled) -> int:  # noqa: ANN001
    """Rewards after the step: the robots on the prey's neighbours, in robot order.

    Adds to ``out.robot_reward[b]`` and the world's team reward; returns how many
    robots are adjacent. A robot off the prey's neighbours gets ``0.0 + 0.0``, which
    adding leaves every sum unchanged (no sum here is ever -0.0), so it is skipped.
    """
    g, who, adj = w.grid, s.who, s.adj4
    p = np.uint64(G.cell_of(w.prey, 0, 0, rules.width))
    k = 0
    for d in range(4):
        y = np.uint64(rules.nbr[p, d])
        if g[0, y] == G.PREDATOR:
            i = who[y]
            j = k  # insertion into robot order (at most four)
            while j > 0 and adj[j - 1] > i:
                adj[j] = adj[j - 1]
                j -= 1
            adj[j] = i
            k += 1
    total = 0.0
    for j in range(k):
        i = adj[j]
        eat = encircled and actions[i] == 0
        rew = rules.w_adj + (rules.w_eat if eat else 0.0)
        out.robot_reward[b, i] += rew
        total += rew
    w.team_reward[0] += total
    return k


@njit(cache=True, _nrt=False)
def fast_episode(b, lineup, play, out, cache, s) -> None:  # noqa: ANN001
    """World ``b``'s episode (``evolution.episodes.episode_world``'s arguments), every
    robot on network ``lineup.net_of[b, 0]`` (its plan built into ``s.plan`` at the
    first cache miss), the game one that :func:`fast_applies` to; the world is already
    placed and started."""
    brain, rules = play.brain, play.rules
    n = lineup.net_of.shape[1]
    w, frozen, actions = s.world, lineup.frozen[b], s.actions
    pc, who = s.pc, s.who
    for i in range(n):
        x = G.cell_of(w.predators, 0, i, rules.width)
        pc[i] = x
        who[x] = i
        if rules.max_cycles > 0:
            out.robot_reward[b, i] += 0.0  # as the general step's first sum (-0.0 -> +0.0)
    adjacent = 0
    wbits = game_key_bits(rules)
    for _ in range(rules.max_cycles):
        for i in range(n):
            s.codes[i] = G.sense_code(w.grid, 0, pc[i], rules.ray)
        _masks(n, frozen, cache, wbits, s, lineup.net_of[b, 0], play.nets, brain.act)
        state = _pick_all(n, frozen, s.entries, actions, w.rng[0], brain.random_ties)
        _move(n, w, actions, rules, s, state)
        G.move_prey(0, w, rules, s.game.seen)
        w.t[0] += 1
        was = w.encircled[0, 0]
        p = np.uint64(G.cell_of(w.prey, 0, 0, rules.width))
        enc = G.is_encircled(w.grid, 0, p, rules.nbr)
        w.encircled[0, 0] = enc
        adjacent += _score(b, w, actions, rules, s, out, enc)
        if enc:
            w.captured_steps[0] += 1
            if w.first_capture[0] < 0:
                w.first_capture[0] = w.t[0]
            if not was:
                w.capture_events[0] += 1
            if rules.end_on_capture:
                break
    store_episode(b, w, adjacent, out)
