"""The task: play genomes in the pursuit game and score them (EvoJAX's "task").

Two evaluation modes (``docs/rules.md``, Evolution):

- ``class``: each genome drives all N robots (identical copies) in its own
  episodes; its fitness is the team's summed reward, averaged over episodes.
- ``team``: one shared episode per evaluation in which robot ``i`` runs genome
  ``i`` of the population; genome ``i``'s fitness is robot ``i``'s own reward.

Everything runs in one compiled call over all worlds of all runs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from evolution import decision as D
from evolution import decoding as DC
from evolution import episodes as K
from evolution.layout import N_INPUT, N_NODES, PARALLEL_MIN
from evolution.network import Networks, NetworkSpec, brain, decode, decode_spec
from pursuit_env import kernels as PK
from pursuit_env import rng as R
from pursuit_env.config import PursuitConfig

EVALUATIONS = ("class", "team")
#: The columns of :attr:`Evaluation.behaviour`.
BEHAVIOUR_COLUMNS = ("team_reward", "capture_rate", "adjacent")


#: Results of a batch of episodes, one entry per world: the kernels' own
#: :class:`evolution.episodes.Episodes` (robot_reward (W, N); team_reward,
#: captured_steps, capture_events, first_capture, adjacent_steps (W,)).
EpisodeBatch = K.Episodes


def play(
    nets: Networks,
    net_of: np.ndarray,
    world_rng: np.ndarray,
    env: PursuitConfig,
    spec: NetworkSpec,
    frozen: np.ndarray | None = None,
) -> EpisodeBatch:
    """Play one episode per world; ``net_of[b, i]`` drives robot ``i`` of world ``b``.

    ``world_rng`` (W,) uint64 generator states (see ``pursuit_env.rng.seed_worlds``).
    ``frozen`` (W, N) bool: robots that always EAT (defective robots).
    """
    n_worlds, n = net_of.shape
    if n != env.n_predators:
        raise ValueError(f"net_of has {n} robots per world, the game has {env.n_predators}")
    if frozen is None:
        frozen = np.zeros((n_worlds, n), np.bool_)
    out = _empty_batch(n_worlds, n)
    kernel = K.run_episodes if n_worlds >= PARALLEL_MIN else K.run_episodes_serial
    lineup = K.Lineup(np.ascontiguousarray(net_of, np.int64),
                      np.ascontiguousarray(world_rng, np.uint64), np.ascontiguousarray(frozen, np.bool_))
    kernel(lineup, nets.kernel_view(), brain(spec), PK.rules(env), out)
    return out


def _empty_batch(n_worlds: int, n: int) -> EpisodeBatch:
    return EpisodeBatch(
        robot_reward=np.zeros((n_worlds, n)),
        team_reward=np.zeros(n_worlds),
        captured_steps=np.zeros(n_worlds, np.int64),
        capture_events=np.zeros(n_worlds, np.int64),
        first_capture=np.zeros(n_worlds, np.int64),
        adjacent_steps=np.zeros(n_worlds, np.int64),
    )


class NetworkStore:
    """The decoded networks of a population, and their action caches, kept across generations.

    Under class evaluation a genome survives many generations of a steady-state
    GA unchanged. The store holds one pruned network per population slot (in
    fixed rows of ``n_descriptors`` edges) and that network's cache from sensor
    code to output tie mask; each evaluation re-decodes only the slots whose
    genome changed and empties only their caches. Results are exactly those of
    :func:`play` on freshly decoded networks: a cache entry is a pure function
    of the network, and the random tie draw is still made at every decision.

    Args:
        spec: the genome-to-network rules.
        fold: fold the copy of the sensor bits onto the bits (an observation mode that
            repeats them, ``PursuitConfig.observation_mode.duplicated``).
        n_slots: population slots (runs x population size).
        code_bits: the sensor codes' width (``PursuitConfig.n_sensor_bits``): it sets the
            caches' keys and entry type (``evolution.decision.cache_dtype``: 2 KiB a slot
            for 16-bit codes). A game with other codes empties the caches.
    """

    def __init__(self, spec: NetworkSpec, fold: bool, n_slots: int, code_bits: int = 16) -> None:
        cap = max(spec.n_descriptors, 1)
        self.spec, self.fold, self.n_slots = spec, fold, n_slots
        self.stored = np.full((n_slots, spec.genome_bits), 255, np.uint8)  # matches no genome
        self.src = np.zeros((n_slots, cap), np.int64)
        self.dst = np.zeros((n_slots, cap), np.int64)
        self.w = np.zeros((n_slots, cap), np.float64)
        self.soff = np.zeros((n_slots, N_NODES + 1), np.int64)
        self._empty_caches(code_bits)

    def _empty_caches(self, code_bits: int) -> None:
        """Empty caches for ``code_bits``-bit codes (a key of another width reads another code)."""
        self.code_bits = int(code_bits)
        self.cache = np.full((self.n_slots, D.CACHE_SIZE), -1, D.cache_dtype(code_bits))

    def sync(self, bits: np.ndarray, slots: np.ndarray) -> None:
        """Bring ``slots`` (distinct) up to date with genomes ``bits`` (n_slots, L)."""
        slots = np.ascontiguousarray(slots, np.int64)
        # Find the changed genomes first (most asked slots are unchanged in a
        # steady-state GA), 8 bytes at a time where the genome length allows.
        if bits.shape[1] % 8 == 0 and bits.flags.c_contiguous:
            a, b = bits.view(np.uint64), self.stored.view(np.uint64)
        else:
            a, b = bits, self.stored
        differ = np.empty(len(slots), np.bool_)
        find = DC.rows_differ if len(slots) >= PARALLEL_MIN else DC.rows_differ_serial
        find(slots, a, b, differ)
        slots = slots[differ]
        if not len(slots):
            return
        kernel = DC.sync_networks if len(slots) >= PARALLEL_MIN else DC.sync_networks_serial
        kernel(slots, bits, self.stored, decode_spec(self.spec, self.fold),
               DC.Edges(self.src, self.dst, self.w, self.soff), self.cache)

    def play(self, slots: np.ndarray, episodes: int, world_rng: np.ndarray, env: PursuitConfig
             ) -> EpisodeBatch:
        """``episodes`` class-evaluation episodes of each slot in ``slots`` (distinct, synced).

        World ``k * episodes + e`` is episode ``e`` of ``slots[k]``.
        """
        if D.key_bits(env.n_sensor_bits) != D.key_bits(self.code_bits):
            self._empty_caches(env.n_sensor_bits)
        n = env.n_predators
        net_of = np.repeat(np.asarray(slots, np.int64), episodes)[:, None].repeat(n, axis=1)
        n_worlds = len(net_of)
        out = _empty_batch(n_worlds, n)
        frozen = np.zeros((n_worlds, n), np.bool_)
        kernel = (K.run_class_episodes if n_worlds >= PARALLEL_MIN
                  else K.run_class_episodes_serial)
        previous = numba.set_parallel_chunksize(1)  # genomes one at a time (see the kernel)
        try:
            kernel(episodes, K.Lineup(net_of, np.ascontiguousarray(world_rng, np.uint64), frozen),
                   D.Nets(self.soff, self.dst.reshape(-1), self.w.reshape(-1)), brain(self.spec),
                   PK.rules(env), out, self.cache)
        finally:
            numba.set_parallel_chunksize(previous)
        return out


def check_compatible(env: PursuitConfig, spec: NetworkSpec) -> None:
    """The descriptor network has 32 inputs: the game must give at most 32 bits."""
    if env.obs_dim > N_INPUT or env.n_sensor_bits > 16:
        raise ValueError(
            f"the descriptor network has 32 inputs; sensor_range must be <= 2 "
            f"(got {env.sensor_range}, {env.obs_dim} observation bits)"
        )


@dataclass
class Evaluation:
    """Fitness of the asked genomes and the episode metrics behind it.

    Attributes:
        fitness: (R, K) mean fitness of each asked genome over its episodes.
        team_reward, captured_steps, capture_events, captured: (R,) means over
            the generation's episodes (under ``team``, the shared episodes).
        behaviour: (R, K, 3) each asked genome's behaviour over its episodes
            (``class`` evaluation; ``None`` under ``team``): columns
            :data:`BEHAVIOUR_COLUMNS`, the mean team reward, the capture rate
            (share of episodes with a capture) and the mean number of robots
            adjacent to a prey per step played.
    """

    fitness: np.ndarray
    team_reward: np.ndarray
    captured_steps: np.ndarray
    capture_events: np.ndarray
    captured: np.ndarray
    behaviour: np.ndarray | None = None


class Evaluator:
    """Scores asked genomes of R lockstep runs (the GA's task).

    Args:
        env: the game.
        spec: the genome-to-network rules.
        evaluation: ``"class"`` or ``"team"``.
        episodes: episodes per evaluation (each genome's fitness is their mean).
        same_episodes: all genomes of one generation of a run meet the same
            episode seeds (common random numbers: a fairer comparison).
        capture_bonus: added to a genome's fitness per step at which the prey
            was encircled (0: the paper's fitness, f1 + f2 alone). The team
            reward reported in the metrics never includes it.
    """

    def __init__(self, env: PursuitConfig, spec: NetworkSpec, evaluation: str = "class",
                 episodes: int = 1, same_episodes: bool = True,
                 capture_bonus: float = 0.0) -> None:
        if evaluation not in EVALUATIONS:
            raise ValueError(f"evaluation must be one of {EVALUATIONS}, got {evaluation!r}")
        if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
            raise ValueError(f"episodes_per_generation must be an integer >= 1, got {episodes!r}")
        check_compatible(env, spec)
        self.env, self.spec, self.evaluation = env, spec, evaluation
        self.episodes, self.same_episodes = episodes, same_episodes
        self.capture_bonus = float(capture_bonus)
        self.fold = env.observation_mode.duplicated
        self._store: NetworkStore | None = None

    def _store_for(self, n_slots: int) -> NetworkStore:
        if self._store is None or self._store.n_slots != n_slots:
            self._store = NetworkStore(self.spec, self.fold, n_slots, self.env.n_sensor_bits)
        return self._store

    def world_seeds(self, episode_seed: np.ndarray, n_genomes: int,
                    episodes: int | None = None) -> np.ndarray:
        """Generator states (R, K, E) for every asked genome's episodes (E: ``episodes``,
        default the evaluator's own)."""
        e = episodes or self.episodes
        seeds = np.ascontiguousarray(episode_seed, np.int64)
        if self.same_episodes:
            per_run = R.seed_runs(seeds, e, 0)
            return np.repeat(per_run[:, None, :], n_genomes, axis=1)
        return R.seed_runs(seeds, n_genomes * e, 0).reshape(len(seeds), n_genomes, e)

    def __call__(self, population: np.ndarray, asked: np.ndarray, episode_seed: np.ndarray,
                 episodes: int | None = None) -> Evaluation:
        """Evaluate ``population[r, asked[r]]`` for every run ``r``.

        Args:
            population: (R, P, L) genomes.
            asked: (R, K) slots to score.
            episode_seed: (R,) one 63-bit seed per run for this generation.
            episodes: episodes per evaluation of this call (default: the evaluator's).
        """
        n_runs, p, _ = population.shape
        n = self.env.n_predators
        e = episodes or self.episodes
        if isinstance(e, bool) or not isinstance(e, int | np.integer) or e < 1:
            raise ValueError(f"episodes must be an integer >= 1, got {e!r}")
        if self.evaluation == "class":
            k = asked.shape[1]
            rng = self.world_seeds(episode_seed, k, e).reshape(-1)
            slots = (np.arange(n_runs)[:, None] * p + asked).reshape(-1)
            if len(np.unique(slots)) == len(slots):
                store = self._store_for(n_runs * p)
                bits = np.ascontiguousarray(population, np.uint8).reshape(n_runs * p, -1)
                store.sync(bits, slots)
                res = store.play(slots, e, rng, self.env)
            else:  # a genome asked twice: two threads must not share its cache
                genomes = population[np.arange(n_runs)[:, None], asked]
                nets = decode(genomes, self.spec, self.fold, prune=True)
                net_of = np.repeat(np.arange(n_runs * k), e)[:, None].repeat(n, axis=1)
                res = play(nets, net_of, rng, self.env, self.spec)
            team = res.team_reward.reshape(n_runs, k, e)
            bonus = self.capture_bonus * res.captured_steps.reshape(n_runs, k, e)
            fitness = (team + bonus).mean(axis=2)
            # An episode that ends at its first capture played that many steps.
            steps = np.full(res.first_capture.shape, self.env.max_cycles, np.int64)
            if self.env.end_on_capture:
                steps = np.where(res.first_capture > 0, res.first_capture, steps)
            adjacent = res.adjacent_steps / steps
            behaviour = np.stack([team.mean(axis=2),
                                  (res.captured_steps.reshape(n_runs, k, e) > 0).mean(axis=2),
                                  adjacent.reshape(n_runs, k, e).mean(axis=2)], axis=2)
            cs = res.captured_steps.reshape(n_runs, k * e)
            ce = res.capture_events.reshape(n_runs, k * e)
            team = team.reshape(n_runs, k * e)
        else:
            if p != n:
                raise ValueError(f"team evaluation needs population size == n_predators "
                                 f"({n}), got {p}")
            nets = decode(population, self.spec, self.fold, prune=True)
            net_of = (np.arange(n_runs)[:, None, None] * p + np.arange(n)[None, None, :])
            net_of = np.broadcast_to(net_of, (n_runs, e, n)).reshape(-1, n)
            rng = self.world_seeds(episode_seed, 1, e).reshape(-1)
            res = play(nets, net_of, rng, self.env, self.spec)
            robot = res.robot_reward.reshape(n_runs, e, n)
            # The bonus is the team's: every robot of an episode gets it.
            robot = robot + self.capture_bonus * res.captured_steps.reshape(n_runs, e, 1)
            fitness = np.take_along_axis(robot.mean(axis=1), asked, axis=1)
            team = res.team_reward.reshape(n_runs, e)
            cs = res.captured_steps.reshape(n_runs, e)
            ce = res.capture_events.reshape(n_runs, e)
            behaviour = None
        return Evaluation(
            fitness=fitness,
            team_reward=team.mean(axis=1),
            captured_steps=cs.mean(axis=1),
            capture_events=ce.mean(axis=1),
            captured=(cs > 0).mean(axis=1),
            behaviour=behaviour,
        )
