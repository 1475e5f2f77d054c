"""The settings of a MARL training run: :class:`MarlConfig`, its checks and memory bound.

One dataclass, one field per setting of ``pursuit baseline train <marl algo>``, each
declared with :func:`pursuit_common.options.option` (its bound or choices, and its rule
under ``--resume``: :data:`RESUMABLE` are the ``resume="free"`` ones);
:func:`check_marl_config` (run by the constructor) validates every field, the
algorithm's own settings (its file in :mod:`baselines.marl_algorithms`) and the
memory the run's buffers need (:func:`check_memory`), before anything is allocated.
Nothing here imports torch.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from baselines import marl_algorithms
from baselines.curriculum import Stage, parse_curriculum
from pursuit_common import options as declared
from pursuit_common.options import option
from pursuit_env.config import PursuitConfig
from pursuit_env.evaluate import HELD_OUT_EPISODES

#: Memory one run's buffers may take (collected batch, replay memory, training batch).
MEMORY_BUDGET = 8 * 2**30


@dataclass
class MarlConfig:
    """Every setting of a MARL training run (one field per CLI flag).

    Attributes:
        algo: a name of :data:`baselines.marl_algorithms.ALGOS` (``mappo``, ``ippo``,
            ``qmix``, ``vdn``, ``iql``, ``masac``, ``isac``).
        agent_steps: training budget in agent-steps (env steps x predators); ``0``: the
            algorithm's default.
        n_worlds: worlds stepped per call; one iteration collects one episode of each.
        seed: seeds the training worlds and the networks.
        reward: ``"team"`` (every predator gets the world's mean reward) or ``"own"``.
        curriculum: a named curriculum (``baselines.curriculum.CURRICULA``) or a list
            of stages; its last stage should be the run's own game.
        lr, gamma: Adam's learning rate; the discount.
        lmbda, clip_epsilon, entropy_coef, epochs, minibatch_frames: PPO's GAE lambda,
            ratio clip, entropy bonus, passes over each iteration's data and minibatch
            size in env steps (on-policy algorithms).
        buffer_frames, batch_frames, updates_per_iteration, eps_start, eps_end: the
            replay memory (env steps), sample size, gradient steps per iteration and
            epsilon-greedy schedule, annealed over the first third (off-policy algorithms).
        hidden, critic_hidden: hidden layer widths of the shared policy and the critic.
        act: how the saved team acts: ``"sample"`` (softmax draw) or ``"argmax"``;
            ``None``: the algorithm's default.
        eval_every, eval_episodes: held-out evaluation every so many iterations, on
            so many episodes of the run's own game.
        final_episodes: episodes of the final held-out evaluation (``summary.json``).
        checkpoint_seconds: wall time between checkpoints.
        threads: torch threads (numba's kernels run on one: their OpenMP pools
            contend with torch's).
        options: the algorithm's own settings (its file's ``settings``, e.g. QMIX's
            ``mixing_embed_dim``); unset ones take their defaults.
        game: game options (:class:`~pursuit_env.config.PursuitConfig` fields).
    """

    algo: str = option("mappo", flag=False, choices=lambda: tuple(marl_algorithms.ALGOS))
    agent_steps: int = option(0, flag=False, bound=(0, 10**11))
    n_worlds: int = option(100, flag=False, bound=(1, 100_000))
    seed: int = option(0, flag=False, bound=(0, 2**32 - 1))
    reward: str = option("team", flag=False, choices=("team", "own"))
    curriculum: Any = option("encircle", flag=False)
    lr: float = option(1e-3, flag=False, real=(1e-8, 1.0))
    gamma: float = option(0.99, flag=False, real=(0.0, 1.0))
    lmbda: float = option(0.9, flag=False, real=(0.0, 1.0))
    clip_epsilon: float = option(0.2, flag=False, real=(1e-4, 10.0))
    entropy_coef: float = option(0.01, flag=False, real=(0.0, 10.0))
    epochs: int = option(4, flag=False, bound=(1, 100))
    minibatch_frames: int = option(500, flag=False, bound=(1, 10**7))
    buffer_frames: int = option(200_000, flag=False, bound=(1, 10**8))
    batch_frames: int = option(256, flag=False, bound=(1, 10**6))
    updates_per_iteration: int = option(50, flag=False, bound=(1, 10**5))
    eps_start: float = option(0.8, flag=False, real=(0.0, 1.0))
    eps_end: float = option(0.05, flag=False, real=(0.0, 1.0))
    hidden: tuple[int, ...] = option((64, 64), flag=False)
    critic_hidden: tuple[int, ...] = option((128, 128), flag=False)
    act: str | None = option(None, flag=False, choices=("sample", "argmax"), nullable=True)
    eval_every: int = option(25, flag=False, bound=(1, 10**6))
    eval_episodes: int = option(200, flag=False, bound=(1, 10**6))
    final_episodes: int = option(HELD_OUT_EPISODES, flag=False, bound=(1, 10**7))
    checkpoint_seconds: float = option(60.0, flag=False, real=(0.0, 1e7), resume="free")
    threads: int = option(1, flag=False, bound=(1, 256), resume="free")
    options: dict[str, Any] = option(default_factory=dict, flag=False)
    game: dict[str, Any] = option(default_factory=dict, flag=False)

    def __post_init__(self) -> None:
        check_marl_config(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> MarlConfig:
        """A config from :meth:`to_dict`'s form (``config.json``); unknown keys are refused."""
        if not isinstance(d, dict):
            raise ValueError(f"a MARL config must be an object of settings, got {type(d).__name__}")
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise ValueError(f"unknown MARL setting(s) {unknown}; allowed: {sorted(names)}")
        return cls(**d)

    @property
    def algorithm(self) -> marl_algorithms.MarlAlgorithm:
        """The algorithm's registry entry."""
        return marl_algorithms.get(self.algo)

    @property
    def action_rule(self) -> str:
        """How the saved team acts (``act`` or the algorithm's default)."""
        return self.act or self.algorithm.act

    def budget(self) -> int:
        """The agent-step budget (``agent_steps`` or the algorithm's default)."""
        return self.agent_steps or self.algorithm.agent_steps

    def game_config(self) -> PursuitConfig:
        """The run's own game (the default game with ``game`` applied)."""
        return PursuitConfig().replace(self.game)

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form (``config.json``, the checkpoint, the sidecar)."""
        d = dataclasses.asdict(self)
        d["hidden"], d["critic_hidden"] = list(self.hidden), list(self.critic_hidden)
        d["curriculum"] = [s.to_dict() for s in self.stages()]
        return d

    def stages(self) -> tuple[Stage, ...]:
        """The curriculum's stages."""
        return parse_curriculum(self.curriculum)


def check_marl_config(cfg: MarlConfig) -> None:
    """Validate every field and the memory the run needs; raises ``ValueError`` naming
    the field and what is allowed."""
    if cfg.algo not in marl_algorithms.ALGOS:
        marl_algorithms.get(cfg.algo)  # the registry's own message
    declared.check(cfg)  # every declared bound and choice, naming the field
    algo = marl_algorithms.get(cfg.algo)
    for name in ("hidden", "critic_hidden"):
        v = getattr(cfg, name)
        if (not isinstance(v, list | tuple) or not 1 <= len(v) <= 8
                or any(isinstance(x, bool) or not isinstance(x, int) or not 1 <= x <= 4096 for x in v)):
            raise ValueError(f"{name} must be 1..8 layer widths in 1..4096, got {v!r}")
        setattr(cfg, name, tuple(v))
    if not isinstance(cfg.options, dict):
        raise ValueError(f"options must be a dict of {cfg.algo}'s settings "
                         f"{sorted(algo.settings)}, got {cfg.options!r}")
    algo.options(cfg.options)
    if not isinstance(cfg.game, dict):
        raise ValueError(f"game must be a dict of game options, got {cfg.game!r}")
    game = cfg.game_config()
    games = [game]
    for k, s in enumerate(cfg.stages()):
        stage_game = s.config(game)
        for attr in ("shape", "n_predators", "n_prey", "obs_dim"):
            if getattr(stage_game, attr) != getattr(game, attr):
                raise ValueError(f"curriculum stage {k} changes {attr}; a stage may change the "
                                 "rules, not the shapes of the game")
        games.append(stage_game)
    check_memory(cfg, games)


def frame_bytes(game: PursuitConfig) -> int:
    """Rough bytes one collected env step takes in TorchRL's tensordicts: observation and
    next observation of every predator, the global state twice, actions, rewards, flags,
    log-probabilities and action scores."""
    n = game.n_predators
    h, w = game.shape
    state = 2 * h * w + 1  # baselines.torchrl_env.state_dim, without importing torch here
    return 8 * (n * game.obs_dim + state) + n * (8 + 4 + 4 + 20 + 6) + 64


def check_memory(cfg: MarlConfig, games: list[PursuitConfig]) -> None:
    """The run's buffers within :data:`MEMORY_BUDGET`, before anything is allocated: the
    batch one iteration collects (of each stage's game), the replay memory and the
    training batch of the off-policy algorithms."""
    budget = MEMORY_BUDGET
    gib = budget // 2**30
    for k, g in enumerate(games):
        need = 3 * cfg.n_worlds * g.max_cycles * frame_bytes(g)  # the batch, its copies, GAE
        if need > budget:
            where = "the game" if k == 0 else f"curriculum stage {k - 1}"
            raise ValueError(f"n_worlds {cfg.n_worlds} x max_cycles {g.max_cycles} ({where}) "
                             f"needs about {need / 2**30:.1f} GiB per iteration; at most "
                             f"{max(1, budget // (3 * cfg.n_worlds * frame_bytes(g)))} cycles fit "
                             f"in {gib} GiB at this n_worlds")
    if not marl_algorithms.get(cfg.algo).on_policy:
        fb = frame_bytes(games[0])
        for name, frames, copies in (("buffer_frames", cfg.buffer_frames, 1),
                                     ("batch_frames", cfg.batch_frames, 8)):
            need = copies * frames * fb
            if need > budget:
                raise ValueError(f"{name} {frames:,} needs about {need / 2**30:.1f} GiB; at most "
                                 f"{budget // (copies * fb):,} fit in {gib} GiB for this game")
        if cfg.batch_frames > cfg.buffer_frames:
            raise ValueError(f"batch_frames ({cfg.batch_frames}) must be at most buffer_frames "
                             f"({cfg.buffer_frames})")


#: The settings a resumed run may change (declared ``resume="free"``).
RESUMABLE = tuple(f.name for f in dataclasses.fields(MarlConfig)
                  if f.metadata["option"].resume == "free")

__all__ = ["MEMORY_BUDGET", "RESUMABLE", "MarlConfig", "check_marl_config", "check_memory", "frame_bytes"]
