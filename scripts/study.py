"""What makes the GA learn to encircle? One factor at a time, then combined.

Each setting evolves ``--seeds`` runs in lockstep for ``--generations``
tournaments, then scores every run's best genome (picked on held-out
episodes) on ``--eval-episodes`` fresh episodes. Results are appended as JSON
lines to ``--out`` (one line per setting), so an interrupted study resumes by
skipping finished settings; ``--plot`` draws the table and figure for the docs.

    python scripts/study.py --phase factors --out docs/study/factors.jsonl
    python scripts/study.py --plot docs/study/factors.jsonl
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

import numpy as np

from evolution.network import NetworkSpec
from evolution.selection import Operators
from evolution.teams import EvolvedTeam
from evolution.trainer import Evolution, EvolveConfig
from pursuit_env.evaluate import run_episodes

# The paper's literal reading (docs/rules.md defaults) as the starting point.
LITERAL = dict(
    network=dict(n_descriptors=100, mapping="ignore", activation="tanh", weight_scale=0.125,
                 ties="lowest", bias=False),
    operators=dict(crossover_rate=0.6, mutation_rate=0.03, mutation_unit="bit",
                   crossover_points="bit"),
    episodes_per_generation=1, method="tournament-2d", evaluation="class", env={},
    capture_bonus=0.0, population=20,
)

FACTORS: dict[str, dict] = {
    "literal (mp 0.03/bit)": {},
    "mp 0.003/bit": {"operators": {"mutation_rate": 0.003}},
    "mp 0.03/descriptor": {"operators": {"mutation_unit": "descriptor"}},
    "ties random": {"network": {"ties": "random"}},
    "ties random + mp 0.03/desc": {"network": {"ties": "random"},
                                   "operators": {"mutation_unit": "descriptor"}},
    "mapping modulo": {"network": {"mapping": "modulo"}, "operators": {"mutation_unit": "descriptor"}},
    "50 descriptors": {"network": {"n_descriptors": 50}, "operators": {"mutation_unit": "descriptor"}},
    "200 descriptors": {"network": {"n_descriptors": 200},
                        "operators": {"mutation_unit": "descriptor"}},
    "identity activation": {"network": {"activation": "identity"},
                            "operators": {"mutation_unit": "descriptor"}},
    "weight scale 1": {"network": {"weight_scale": 1.0}, "operators": {"mutation_unit": "descriptor"}},
    "bias input": {"network": {"bias": True}, "operators": {"mutation_unit": "descriptor"}},
    "3 episodes/eval": {"episodes_per_generation": 3, "operators": {"mutation_unit": "descriptor"}},
    "crossover at descriptors": {"operators": {"mutation_unit": "descriptor",
                                               "crossover_points": "descriptor"}},
    "team evaluation": {"evaluation": "team", "operators": {"mutation_unit": "descriptor"}},
}

COMBINED: dict[str, dict] = {
    "random ties + desc mut": {"network": {"ties": "random"},
                               "operators": {"mutation_unit": "descriptor"}},
    "random ties + desc mut + 3 eps": {"network": {"ties": "random"}, "episodes_per_generation": 3,
                                       "operators": {"mutation_unit": "descriptor"}},
    "random ties + desc mut + modulo": {"network": {"ties": "random", "mapping": "modulo"},
                                        "operators": {"mutation_unit": "descriptor"}},
    "random ties + desc mut + bias": {"network": {"ties": "random", "bias": True},
                                      "operators": {"mutation_unit": "descriptor"}},
    "random ties + desc mut + modulo + 3 eps": {
        "network": {"ties": "random", "mapping": "modulo"}, "episodes_per_generation": 3,
        "operators": {"mutation_unit": "descriptor"}},
    "random ties + desc mut 0.01": {"network": {"ties": "random"},
                                    "operators": {"mutation_unit": "descriptor",
                                                  "mutation_rate": 0.01}},
    "random ties + desc mut 0.1": {"network": {"ties": "random"},
                                   "operators": {"mutation_unit": "descriptor",
                                                 "mutation_rate": 0.1}},
}


def _explore() -> dict[str, dict]:
    """Random ties (the only way a blind robot can wander) x search settings."""
    out = {}
    for mapping in ("ignore", "modulo"):
        for nd in (20, 100):
            for eps in (1, 3):
                out[f"rt {mapping} {nd}d {eps}ep"] = {
                    "network": {"ties": "random", "mapping": mapping, "n_descriptors": nd},
                    "episodes_per_generation": eps,
                    "operators": {"mutation_unit": "descriptor", "mutation_rate": 0.05}}
    return out


EXPLORE = _explore()

_RT = {"ties": "random", "mapping": "modulo", "n_descriptors": 100}
_DM = {"mutation_unit": "descriptor", "mutation_rate": 0.05}
ROUND2: dict[str, dict] = {
    "rtm f2x4": {"network": _RT, "operators": _DM, "env": {"reward_eat": 4.0}},
    "rtm f2x4 3ep": {"network": _RT, "operators": _DM, "env": {"reward_eat": 4.0},
                     "episodes_per_generation": 3},
    "rtm mp0.15": {"network": _RT, "operators": {**_DM, "mutation_rate": 0.15}},
    "rtm 200d": {"network": {**_RT, "n_descriptors": 200}, "operators": _DM},
    "rtm bias": {"network": {**_RT, "bias": True}, "operators": _DM},
    "rtm total": {"network": _RT, "operators": _DM, "method": "total"},
    "rtm f2x4 total": {"network": _RT, "operators": _DM, "method": "total",
                       "env": {"reward_eat": 4.0}},
}


_RI = {"ties": "random", "mapping": "ignore", "n_descriptors": 100}
ROUND3: dict[str, dict] = {
    "rtm f1 0.25 f2 4": {"network": _RT, "operators": _DM,
                         "env": {"reward_adjacent": 0.25, "reward_eat": 4.0}},
    "rtm f2 only": {"network": _RT, "operators": _DM,
                    "env": {"reward_adjacent": 0.0, "reward_eat": 1.0}},
    "rtm f2x4 5ep": {"network": _RT, "operators": _DM, "env": {"reward_eat": 4.0},
                     "episodes_per_generation": 5},
    "rti f2x4 3ep mp0.1": {"network": _RI, "operators": {**_DM, "mutation_rate": 0.1},
                           "env": {"reward_eat": 4.0}, "episodes_per_generation": 3},
}


ROUND4: dict[str, dict] = {
    "rtm bonus 20": {"network": _RT, "operators": _DM, "capture_bonus": 20.0},
    "rtm bonus 50": {"network": _RT, "operators": _DM, "capture_bonus": 50.0},
    "rti bonus 20": {"network": _RI, "operators": _DM, "capture_bonus": 20.0},
    "rtm bonus 20 3ep": {"network": _RT, "operators": _DM, "capture_bonus": 20.0,
                         "episodes_per_generation": 3},
}


ROUND5: dict[str, dict] = {
    "rtm prey-ties random": {"network": _RT, "operators": _DM, "env": {"prey_policy": "random_ties"}},
    "rtm prey-ties random bonus 20": {"network": _RT, "operators": _DM, "capture_bonus": 20.0,
                                      "env": {"prey_policy": "random_ties"}},
    "rtm bias prey-ties random": {"network": {**_RT, "bias": True}, "operators": _DM,
                                  "env": {"prey_policy": "random_ties"}},
}


ROUND6: dict[str, dict] = {
    "curriculum: random-tie prey + bonus 20, then paper prey + bonus 20": {
        "stages": [{"network": _RT, "operators": _DM, "capture_bonus": 20.0,
                    "env": {"prey_policy": "random_ties"}}],
        "network": _RT, "operators": _DM, "capture_bonus": 20.0},
    "curriculum: random-tie prey + bonus 20, then paper prey, paper fitness": {
        "stages": [{"network": _RT, "operators": _DM, "capture_bonus": 20.0,
                    "env": {"prey_policy": "random_ties"}}],
        "network": _RT, "operators": _DM},
    "curriculum (bias): random-tie prey + bonus 20, then paper prey + bonus 20": {
        "stages": [{"network": {**_RT, "bias": True}, "operators": _DM, "capture_bonus": 20.0,
                    "env": {"prey_policy": "random_ties"}}],
        "network": {**_RT, "bias": True}, "operators": _DM, "capture_bonus": 20.0},
}


ROUND7: dict[str, dict] = {  # full length (run with --generations 20000)
    "20k: rtm prey-ties random bonus 20": {"network": _RT, "operators": _DM,
                                          "capture_bonus": 20.0, "env": {"prey_policy": "random_ties"}},
    "20k: defaults (rtm bias), paper prey, bonus 20": {"network": {**_RT, "bias": True},
                                                       "operators": _DM, "capture_bonus": 20.0},
}


ROUND8: dict[str, dict] = {
    "defaults, population 100": {"network": {**_RT, "bias": True}, "operators": _DM,
                                 "population": 100},
    "defaults, population 100, capture bonus 20": {"network": {**_RT, "bias": True},
                                                   "operators": _DM, "population": 100,
                                                   "capture_bonus": 20.0},
}


def make_config(overrides: dict, generations: int) -> EvolveConfig:
    """LITERAL updated by ``overrides`` (nested for network/operators)."""
    d = json.loads(json.dumps(LITERAL))
    for k, v in overrides.items():
        if isinstance(v, dict):
            d[k].update(v)
        else:
            d[k] = v
    return EvolveConfig(
        method=d["method"], generations=generations, evaluation=d["evaluation"],
        episodes_per_generation=d["episodes_per_generation"],
        network=NetworkSpec(**d["network"]), operators=Operators(**d["operators"]),
        env=d["env"], capture_bonus=d["capture_bonus"], population=d["population"],
        checkpoint_every=0, final_episodes=20,
    )


def run_setting(name: str, cfg: EvolveConfig, seeds: list[int], eval_episodes: int,
                stages: list[EvolveConfig] = ()) -> dict:
    """Evolve (through each stage in turn), then score each run's best team on held-out episodes.

    A stage continues from the previous stage's population (a curriculum);
    the reported config and scores are the last stage's.
    """
    t0 = time.time()
    curve_parts = []
    population = None
    for stage_cfg in [*stages, cfg]:
        evo = Evolution(stage_cfg, seeds)
        if population is not None:
            evo.state.population[:] = population
        for _ in range(stage_cfg.generations):
            evo.step()
        population = evo.state.population.copy()
        curve_parts.append(evo.metrics)
    metrics = np.concatenate(curve_parts, axis=1)
    fit = evo.final_fitness()
    finals = []
    # Held-out scores always use the paper's reward weights, whatever the fitness used.
    paper = dataclasses.replace(cfg.env_config(), reward_adjacent=1.0, reward_eat=1.0)
    for r in range(len(seeds)):
        team = EvolvedTeam(evo.best_team(r, fit), cfg.network, paper, seed=r)
        m = run_episodes(team, paper, eval_episodes, seed=10_000 + r)
        finals.append((float(m["team_reward"].mean()), float(m["captured"].mean())))
    total = metrics.shape[1]
    tail = max(1, total // 10)
    curve = metrics[:, :, 0]
    w = max(1, total // 50)
    smooth = np.stack([np.convolve(c, np.ones(w) / w, mode="valid")[::w] for c in curve])
    return {
        "name": name, "config": cfg.to_dict(), "seeds": seeds, "wall_s": time.time() - t0,
        "train_reward_first": float(curve[:, :tail].mean()),
        "train_reward_last": float(curve[:, -tail:].mean()),
        "train_capture_last": float(metrics[:, -tail:, 5].mean()),
        "stages": [st.to_dict() for st in stages],
        "heldout_reward": [f[0] for f in finals], "heldout_capture": [f[1] for f in finals],
        "curve": smooth.mean(axis=0).round(3).tolist(),
    }


def plot(path: Path) -> None:
    """Markdown table and a curve figure next to the JSONL file."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    lines = ["| setting | train reward first 10% | last 10% | held-out team reward | "
             "held-out capture rate | wall s |", "|---|---|---|---|---|---|"]
    fig, ax = plt.subplots(figsize=(9, 5))
    for r in rows:
        hr, hc = np.array(r["heldout_reward"]), np.array(r["heldout_capture"])
        lines.append(f"| {r['name']} | {r['train_reward_first']:.1f} | {r['train_reward_last']:.1f} "
                     f"| {hr.mean():.1f} ± {hr.std():.1f} | {hc.mean():.0%} ± {hc.std():.0%} "
                     f"| {r['wall_s']:.0f} |")
        gens = r["config"]["generations"] + sum(st["generations"] for st in r.get("stages", []))
        x = np.linspace(0, gens, len(r["curve"]))
        ax.plot(x, r["curve"], label=r["name"])
    ax.set_xlabel("generation (tournament)")
    ax.set_ylabel("team reward (mean over seeds, smoothed)")
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path.with_suffix(".png"), dpi=110)
    path.with_suffix(".md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


def main() -> None:
    """Run a phase of the study, or plot one."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--phase", default="factors",
                    choices=["factors", "combined", "explore", "round2", "round3", "round4",
                             "round5", "round6", "round7",
                             "round8"])
    ap.add_argument("--generations", type=int, default=3000)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--eval-episodes", type=int, default=300)
    ap.add_argument("--out", type=Path, default=Path("docs/study/factors.jsonl"))
    ap.add_argument("--only", default="", help="comma-separated setting names")
    ap.add_argument("--plot", type=Path)
    a = ap.parse_args()
    if a.plot:
        plot(a.plot)
        return
    a.out.parent.mkdir(parents=True, exist_ok=True)
    done = set()
    if a.out.exists():
        done = {json.loads(x)["name"] for x in a.out.read_text().splitlines() if x.strip()}
    settings = {"factors": FACTORS, "combined": COMBINED, "explore": EXPLORE,
                "round2": ROUND2, "round3": ROUND3,
                "round4": ROUND4, "round5": ROUND5,
                "round6": ROUND6, "round7": ROUND7,
                "round8": ROUND8}[a.phase]
    only = {s for s in a.only.split(",") if s}
    for name, ov in settings.items():
        if name in done or (only and name not in only):
            continue
        ov = dict(ov)
        stages = [make_config(st, a.generations) for st in ov.pop("stages", [])]
        cfg = make_config(ov, a.generations)
        res = run_setting(name, cfg, list(range(a.seeds)), a.eval_episodes, stages)
        with a.out.open("a") as f:
            f.write(json.dumps(res) + "\n")
        print(f"{name}: train {res['train_reward_first']:.1f} -> {res['train_reward_last']:.1f}, "
              f"held-out {np.mean(res['heldout_reward']):.1f} "
              f"capture {np.mean(res['heldout_capture']):.0%} ({res['wall_s']:.0f}s)", flush=True)


if __name__ == "__main__":
    main()
