"""The pursuit game as a BenchMARL task (over the native batched TorchRL env).

BenchMARL builds its experiments from a :class:`~benchmarl.environments.TaskClass`:
this one returns :class:`~baselines.torchrl_env.PursuitTorchEnv` with
``num_envs`` worlds, one group (``"agents"``: the 20 predators, one shared
policy), the global ``"state"`` for centralised critics (MAPPO, QMIX's mixer),
and discrete actions. Its config holds the game and the env's options::

    task = PursuitTask.PURSUIT.get_task({"game": {"prey_policy": "random_ties"},
                                         "reward": "team", "capture_bonus": 20.0})

``game`` is a dict of :class:`~pursuit_env.config.PursuitConfig` fields
(observation, prey policy, grid, ...); ``reward``, ``capture_bonus`` and
``state`` are :class:`PursuitTorchEnv`'s.

The task is declared the way BenchMARL declares its own: :class:`TaskConfig` (the
typed config) and its YAML shipped in the package (``baselines/conf/task/pursuit/
pursuit.yaml``), so ``PursuitTask.PURSUIT.get_from_yaml()`` loads the default
task, and importing this module registers ``"pursuit/pursuit"`` in BenchMARL's
``task_config_registry`` beside vmas and the others (BenchMARL's ``Benchmark``
takes the task like any of them). Needs the ``marl`` extra.
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from benchmarl.environments import task_config_registry
from benchmarl.environments.common import Task, TaskClass
from torchrl.data import Composite
from torchrl.envs import EnvBase

from baselines.torchrl_env import GROUP, PursuitTorchEnv
from pursuit_env.config import PursuitConfig

TASK_KEYS = ("game", "reward", "capture_bonus", "state")
#: The task's YAML (package data).
YAML = Path(__file__).parent / "conf" / "task" / "pursuit" / "pursuit.yaml"


@dataclass
class TaskConfig:
    """The pursuit task's config, typed (BenchMARL checks a task's YAML against such a class).

    Attributes:
        game: game options (:class:`~pursuit_env.config.PursuitConfig` fields).
        reward: ``"team"`` (every predator gets its world's mean reward) or ``"own"``.
        capture_bonus: reward per step a prey is encircled, split over the predators.
        state: the global state of centralised critics: ``"prey_centred"`` or ``"grid"``.
    """

    game: dict[str, Any] = field(default_factory=dict)
    reward: str = "team"
    capture_bonus: float = 0.0
    state: str = "prey_centred"

    def __post_init__(self) -> None:
        from baselines.torchrl_env import REWARD_MODES, STATE_MODES

        if not isinstance(self.game, dict):
            raise ValueError(f"task game must be a dict of game options, got {self.game!r}")
        PursuitConfig().replace(self.game)
        if self.reward not in REWARD_MODES:
            raise ValueError(f"task reward must be one of {REWARD_MODES}, got {self.reward!r}")
        if self.state not in STATE_MODES:
            raise ValueError(f"task state must be one of {STATE_MODES}, got {self.state!r}")
        b = self.capture_bonus
        if isinstance(b, bool) or not isinstance(b, int | float) or not 0 <= b <= 1e6:
            raise ValueError(f"task capture_bonus must be a number in [0, 1e6], got {b!r}")


def check_task_config(config: dict[str, Any]) -> dict[str, Any]:
    """Validate a task config (keys :data:`TASK_KEYS`); returns a deep copy."""
    if not isinstance(config, dict):
        raise ValueError(f"task config must be a dict with keys {TASK_KEYS}, got {config!r}")
    unknown = sorted(set(config) - set(TASK_KEYS))
    if unknown:
        raise ValueError(f"unknown task config key(s) {unknown}; allowed: {list(TASK_KEYS)}")
    cfg = copy.deepcopy(config)
    PursuitConfig().replace(cfg.get("game"))
    return cfg


class PursuitTaskClass(TaskClass):
    """BenchMARL's view of the pursuit game (see the module docstring)."""

    def game(self) -> PursuitConfig:
        """The task's game."""
        return PursuitConfig().replace(self.config.get("game"))

    def get_env_fun(self, num_envs: int, continuous_actions: bool, seed: int | None,
                    device: Any) -> Callable[[], EnvBase]:
        """A factory of ``num_envs`` batched worlds."""
        cfg = check_task_config(self.config)
        game = self.game()
        opts = {k: cfg[k] for k in ("reward", "capture_bonus", "state") if k in cfg}
        return lambda: PursuitTorchEnv(num_envs, game, seed=0 if seed is None else int(seed),
                                       device=device, **opts)

    def supports_continuous_actions(self) -> bool:
        """No: five discrete actions."""
        return False

    def supports_discrete_actions(self) -> bool:
        """Yes."""
        return True

    def has_render(self, env: EnvBase) -> bool:
        """No rendering through BenchMARL (``pursuit eval --gif`` draws episodes)."""
        return False

    def max_steps(self, env: EnvBase) -> int:
        """The episode length ``max_cycles``."""
        return self.game().max_cycles

    def group_map(self, env: EnvBase) -> dict[str, list[str]]:
        """One group: every predator."""
        return {GROUP: [f"predator_{i}" for i in range(self.game().n_predators)]}

    def observation_spec(self, env: EnvBase) -> Composite:
        """The predators' observations (the global state is :meth:`state_spec`)."""
        spec = env.full_observation_spec_unbatched.clone()
        del spec["state"]
        return spec

    def info_spec(self, env: EnvBase) -> Composite | None:
        """No per-agent info."""
        return None

    def state_spec(self, env: EnvBase) -> Composite | None:
        """The global state for centralised critics."""
        return Composite({"state": env.full_observation_spec_unbatched["state"].clone()})

    def action_spec(self, env: EnvBase) -> Composite:
        """``("agents", "action")``: Categorical(5) per predator."""
        return env.full_action_spec_unbatched

    def action_mask_spec(self, env: EnvBase) -> Composite | None:
        """No action masks: every action is always legal."""
        return None

    @staticmethod
    def env_name() -> str:
        """BenchMARL's environment name."""
        return "pursuit"


class PursuitTask(Task):
    """BenchMARL's enum of pursuit tasks: the one game, configured by its task config."""

    PURSUIT = None

    @staticmethod
    def associated_class() -> type[PursuitTaskClass]:
        """The task class."""
        return PursuitTaskClass

    @staticmethod
    def env_name() -> str:
        """The environment's name (its folder under ``conf/task``)."""
        return "pursuit"

    def get_from_yaml(self, path: str | None = None) -> PursuitTaskClass:
        """The task with its config from ``path`` (default: the YAML shipped in the package),
        checked by :class:`TaskConfig`."""
        import yaml

        with open(YAML if path is None else path) as f:
            raw = yaml.safe_load(f) or {}
        if not isinstance(raw, dict):
            raise ValueError(f"{path or YAML}: a task config must be a mapping of {TASK_KEYS}")
        raw.pop("defaults", None)  # hydra's composition list, not a setting
        unknown = sorted(set(raw) - set(TASK_KEYS))
        if unknown:
            raise ValueError(f"{path or YAML}: unknown task config key(s) {unknown}; allowed: "
                             f"{list(TASK_KEYS)}")
        return self.get_task(dataclasses.asdict(TaskConfig(**raw)))


# BenchMARL's registry of tasks by "<environment>/<task>" (its hydra runner's lookup).
task_config_registry.setdefault("pursuit/pursuit", PursuitTask.PURSUIT)


def register_hydra() -> None:
    """The task's typed config in hydra's ConfigStore, under the name its YAML's defaults
    list (``pursuit_pursuit_config``), as BenchMARL stores its own tasks' configs: then
    ``python -m benchmarl.run algorithm=mappo task=pursuit/pursuit`` composes and checks
    the task (the search path comes from ``hydra_plugins.pursuit_toolkit``)."""
    from hydra.core.config_store import ConfigStore

    ConfigStore.instance().store(name="pursuit_pursuit_config", group="task", node=TaskConfig)

__all__ = ["PursuitTask", "PursuitTaskClass", "TASK_KEYS", "TaskConfig", "YAML", "check_task_config",
           "register_hydra"]
