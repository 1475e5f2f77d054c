"""Early bounds: every size the command line or the API accepts is checked before any work.

A value too large to run (tens of GB of tables, an evaluation that would take
years, a seed that overflows 64 bits) is rejected up front with one line naming
the field and the allowed range, before a folder is created or a byte written.
Each field's own range is declared once, on the field (``bound=`` of
:func:`pursuit_common.options.option`, with the limits below): the flag's type and the
config's check read it. What no single field decides -- the memory and the work
a whole configuration needs -- is :func:`check_work`, which
``EvolveConfig.__post_init__`` runs, so a config that exists fits the bounds.
"""

from __future__ import annotations

from typing import Any

from evolution import selection
from pursuit_common.cli_args import int_in  # noqa: F401 - the flags' integer type
from pursuit_env.config import PursuitConfig

#: Largest seed of an evolution (the derived seeds add offsets below 2**62).
MAX_EVOLVE_SEED = 2**62
#: Largest seed of an evaluation (seeds are 63-bit).
MAX_EVAL_SEED = 2**63 - 1
MAX_POPULATION = 100_000
MAX_GENERATIONS = 100_000_000
MAX_EPISODES = 10_000_000
#: Most restarts of one ``pursuit evolve`` (R runs in lockstep).
MAX_RESTARTS = 1000
#: Memory the per-generation episode tables may take.
MEMORY_BUDGET = 4 * 2**30
#: Most agent-steps (robots and prey, every episode of every restart) one generation may
#: play: about 10 s a generation at the kernels' fastest, hours for a whole run.
MAX_AGENT_STEPS_PER_GENERATION = 10**9


def check_int(name: str, value: Any, low: int, high: int) -> int:
    """``value`` as an int in ``low..high``, else a ValueError naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise ValueError(f"{name} must be an integer in {low}..{high}, got {value!r}")
    return value


def episode_bytes(env: PursuitConfig) -> int:
    """Rough bytes one world of ``env`` takes in the evaluation tables."""
    h, w = env.shape
    return h * w + 9 * env.n_predators + 16 * (env.n_predators + env.n_prey) + 64


def check_work(config: Any) -> None:
    """The memory and work an :class:`~evolution.trainer.EvolveConfig` needs, curriculum
    included, within the limits above (its fields' own ranges are already checked)."""
    n_runs = config.restarts
    # The curriculum's stages are held to the same bounds as the run's own game: each
    # stage has its own game and its own episodes per evaluation.
    stages = config.resolved_stages()
    for st in stages:
        final = st.index == len(stages) - 1
        where = "" if final else f"stages[{st.index}]."
        if not final:  # the final phase's are the config's own fields
            check_int(f"{where}episodes_per_generation", st.episodes_per_generation, 1,
                      MAX_EPISODES)
            check_int(f"{where}generations", st.generations, 0, MAX_GENERATIONS)
        env = st.config
        phases = [("episodes_per_generation", st.episodes_per_generation)]
        if final:
            phases.append(("final_episodes", config.final_episodes))
        per_world = episode_bytes(env)
        for name, episodes in phases:
            need = n_runs * config.population * episodes * per_world
            if need > MEMORY_BUDGET:
                most = max(1, MEMORY_BUDGET // (n_runs * config.population * per_world))
                raise ValueError(f"{where}{name} {episodes} x population {config.population} x "
                                 f"restarts {n_runs} needs about "
                                 f"{need / 2**30:.0f} GiB of episode tables; at most {most} "
                                 f"episodes fit in {MEMORY_BUDGET // 2**30} GiB at this "
                                 f"population and game")
        played = st.episodes_per_generation * (
            selection.registry[config.method].evaluated_per_generation(config.population)
            if config.evaluation == "class" else 1)
        steps = n_runs * played * env.max_cycles * (env.n_predators + env.n_prey)
        if steps > MAX_AGENT_STEPS_PER_GENERATION:
            raise ValueError(f"{where}episodes_per_generation {st.episodes_per_generation} x "
                             f"max_cycles {env.max_cycles} x {env.n_predators + env.n_prey} "
                             f"robots and prey x restarts {n_runs} is {steps:.3g} agent-steps a "
                             f"generation; at most {MAX_AGENT_STEPS_PER_GENERATION:.0e} are "
                             "allowed (use fewer episodes, cycles or robots)")
    genome_bytes = n_runs * (config.population * config.network.genome_bits
                             + selection.registry[config.method].state_bytes(
                                 config.population, config.network.genome_bits))
    if genome_bytes > MEMORY_BUDGET:
        raise ValueError(f"population {config.population} x restarts {n_runs} x "
                         f"{config.network.genome_bits}-bit genomes (and the state of method "
                         f"{config.method!r}) "
                         f"needs {genome_bytes / 2**30:.0f} GiB; use fewer genomes or descriptors")
