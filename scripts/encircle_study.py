"""Search methods side by side: which one evolves encirclement from random genomes?

Each setting evolves one run per seed (in lockstep: the same numbers as one
``pursuit evolve`` per seed), picks each run's best genome the way
``pursuit evolve`` does, and scores it exactly as
``pursuit eval RUN --episodes 1000 --seed 777`` does. One JSON line per setting
(held-out results per seed, a thinned learning curve, episodes and env steps
played, wall and CPU seconds) is appended to ``--out``; finished settings are
skipped, so an interrupted study resumes. ``--plot`` writes the table and figure.

    NUMBA_NUM_THREADS=1 python scripts/encircle_study.py --settings default --seeds 0 1 2
    python scripts/encircle_study.py --plot docs/study/methods.jsonl
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from evolution.curriculum import check_stages
from evolution.teams import EvolvedTeam
from evolution.trainer import DEFAULT_RECIPE, Evolution, EvolveConfig
from pursuit_env.evaluate import run_episodes

BASE = EvolveConfig().to_dict()
RECIPE = {**BASE, **DEFAULT_RECIPE, "stages": list(check_stages(DEFAULT_RECIPE["stages"]))}
PAPER_STAGE = {"generations": 3000, "game": {"prey_policy": "random_ties"}, "capture_bonus": 20.0}

STAGE1 = {"generations": 2000, "game": {"prey_policy": "random_ties"}, "capture_bonus": 20.0,
          "episodes_per_generation": 10}

SETTINGS: dict[str, dict] = {
    # The default of `pursuit evolve`: 2,000 generations against the random-tie prey
    # with the capture bonus at 10 episodes, then 4,000 against the paper's prey at 20.
    "curriculum 2000+4000, 10 then 20 eps": RECIPE,
    # A longer variant: 2,000 + 4,000 generations at 10 episodes, then 4,000 at 20.
    "curriculum 2000+4000+4000, 10, 10, 20 eps": {
        **RECIPE, "generations": 10000, "final_episodes": 200,
        "stages": [STAGE1, {"generations": 4000, "episodes_per_generation": 10}]},
    # The two-phase curriculum as first measured: 3,000 + 3,000 generations, 10 episodes.
    "curriculum 3000+3000, 10 eps": {**BASE, "generations": 6000, "episodes_per_generation": 10,
                                     "stages": [PAPER_STAGE]},
    # The first version with single-episode evaluation.
    "default, 1 episode": {**BASE, "generations": 6000, "episodes_per_generation": 1,
                           "stages": [{**STAGE1, "episodes_per_generation": 1}]},
    # Without the curriculum: the mean over 10 episodes alone, 6,000 generations.
    "no curriculum, 10 eps": {**BASE, "generations": 6000, "episodes_per_generation": 10},
    # Team-level novelty search, no curriculum.
    "novelty, 10 eps": {**BASE, "method": "novelty", "generations": 6000,
                        "episodes_per_generation": 10},
    # Three islands of 20 with the first curriculum, at its episode budget.
    "islands 3x20 + curriculum": {
        **BASE, "method": "islands", "population": 60, "generations": 2000,
        "episodes_per_generation": 20, "stages": [{**STAGE1, "generations": 667}]},
    # MAP-Elites (20 children a generation against a tournament's 16) with the first
    # curriculum at its episode budget: 1,600 generations at 10 episodes, 3,200 at 20,
    # the pick on 50 held-out episodes like the other single-run rows.
    "map-elites + curriculum, same episode budget": {
        **RECIPE, "method": "map-elites", "generations": 4800, "final_episodes": 50,
        "stages": [{**STAGE1, "generations": 1600}]},
    # MAP-Elites without the curriculum at the episode budget of "novelty, 10 eps".
    "map-elites, 10 eps": {**BASE, "method": "map-elites", "generations": 4800,
                           "episodes_per_generation": 10},
    # CMA-ES over the 85 direct weights with the first curriculum, at its episode budget:
    # it evaluates all 20 candidates a generation (a tournament 16), so 1,600 + 3,200.
    "cmaes + curriculum, same episode budget": {
        **BASE, "method": "cmaes", "generations": 4800, "episodes_per_generation": 20,
        "stages": [{**STAGE1, "generations": 1600}]},
    # The same with lambda = 40 and 80 candidates a generation (fewer generations, same budget).
    "cmaes (population 40) + curriculum, same episode budget": {
        **BASE, "method": "cmaes", "population": 40, "generations": 2400,
        "episodes_per_generation": 20, "stages": [{**STAGE1, "generations": 800}]},
    "cmaes (population 80) + curriculum, same episode budget": {
        **BASE, "method": "cmaes", "population": 80, "generations": 1200,
        "episodes_per_generation": 20, "stages": [{**STAGE1, "generations": 400}]},
    "cmaes (population 160) + curriculum, same episode budget": {
        **BASE, "method": "cmaes", "population": 160, "generations": 600,
        "episodes_per_generation": 20, "stages": [{**STAGE1, "generations": 200}]},
    # CMA-ES without the curriculum at the episode budget of "no curriculum, 10 eps".
    "cmaes, 10 eps": {**BASE, "method": "cmaes", "generations": 4800,
                      "episodes_per_generation": 10},
    "cmaes (population 80), 10 eps": {**BASE, "method": "cmaes", "population": 80,
                                      "generations": 1200, "episodes_per_generation": 10},
}


def heldout(team: EvolvedTeam, episodes: int = 1000, seed: int = 777) -> dict:
    """``pursuit eval RUN --episodes 1000 --seed 777``: mean team reward and capture rate."""
    team = EvolvedTeam(team.genomes, team.spec, team.env, seed=seed)
    m = run_episodes(team, team.env, episodes, seed=seed)
    return {"team_reward": float(m["team_reward"].mean()), "captured": float(m["captured"].mean())}


def run_setting(name: str, d: dict, seeds: list[int], generations: int | None) -> dict:
    """Evolve ``seeds`` in lockstep under setting ``d``; return the JSON line."""
    if generations:
        d = {**d, "generations": generations}
    cfg = EvolveConfig.from_dict(d)
    evo = Evolution(cfg, seeds)
    w0, c0 = time.time(), time.process_time()
    while evo.generation < cfg.generations:
        evo.step()
    fitness = evo.final_fitness()
    wall, cpu = time.time() - w0, time.process_time() - c0
    per_seed = []
    for r, s in enumerate(seeds):
        team = EvolvedTeam(evo.best_team(r, fitness), cfg.network, evo.env, seed=s)
        per_seed.append({"seed": s, **heldout(team)})
    win = max(1, cfg.generations // 60)
    curve = evo.metrics[:, : cfg.generations // win * win, [0, 5]]
    curve = curve.reshape(len(seeds), -1, win, 2).mean(axis=2)
    row = {"setting": name, "config": cfg.to_dict(), "seeds": seeds, "per_seed": per_seed,
            "episodes_per_run": int(evo.cost[:, 0].sum()),
            "env_steps_per_run": int(evo.cost[:, 1].sum()),
            "wall_s_all_seeds": wall, "cpu_s_all_seeds": cpu, "curve_window": win,
            "curve": np.round(curve, 3).tolist()}
    method = evo.selection.summary(evo.state)  # e.g. an archive's coverage per seed
    if method:
        row["method"] = method
    return row


def plot(path: Path) -> None:
    """Write ``<stem>.md`` (a table) and ``<stem>.png`` (the curves) beside ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [json.loads(x) for x in path.read_text().splitlines() if x.strip()]
    lines = ["| setting | seeds | held-out team reward per seed | capture rate per seed | "
             "episodes per run | CPU s per run |", "|---|---|---|---|---:|---:|"]
    for r in rows:
        n = len(r["seeds"])
        rew = " / ".join(f"{p['team_reward']:.1f}" for p in r["per_seed"])
        cap = " / ".join(f"{p['captured']:.0%}" for p in r["per_seed"])
        lines.append(f"| {r['setting']} | {', '.join(map(str, r['seeds']))} | {rew} | {cap} | "
                     f"{r['episodes_per_run']:,} | {r['cpu_s_all_seeds'] / n:.0f} |")
    path.with_suffix(".md").write_text("\n".join(lines) + "\n")
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for i, r in enumerate(rows):
        c = np.array(r["curve"])
        x = (np.arange(c.shape[1]) + 1) * r["curve_window"]
        for k, ax in enumerate(axes):
            ax.plot(x, c[:, :, k].mean(axis=0), color=f"C{i}", label=r["setting"])
    axes[0].set_ylabel("team reward per episode (training game)")
    axes[1].set_ylabel("capture rate (training game)")
    for ax in axes:
        ax.set_xlabel("generation")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path.with_suffix(".png"), dpi=90)


def main() -> None:
    """Run the chosen settings (or plot a finished file)."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--settings", nargs="*", default=list(SETTINGS), choices=list(SETTINGS))
    p.add_argument("--seeds", nargs="*", type=int, default=[0, 1, 2])
    p.add_argument("--generations", type=int, help="override every setting's generations")
    p.add_argument("--out", type=Path, default=Path("docs/study/methods.jsonl"))
    p.add_argument("--plot", type=Path, metavar="JSONL")
    a = p.parse_args()
    if a.plot:
        plot(a.plot)
        return
    done = set()
    if a.out.exists():
        done = {json.loads(x)["setting"] for x in a.out.read_text().splitlines() if x.strip()}
    for name in a.settings:
        if name in done:
            continue
        row = run_setting(name, SETTINGS[name], a.seeds, a.generations)
        with a.out.open("a") as f:
            f.write(json.dumps(row) + "\n")
        print(name, [(p["team_reward"], p["captured"]) for p in row["per_seed"]],
              f"cpu {row['cpu_s_all_seeds']:.0f}s", flush=True)


if __name__ == "__main__":
    main()
