"""The sweep reports made by replaying teams: behaviour phases of the snapshot teams and the
final teams' robustness to frozen robots (``phases.csv/.png``, ``robustness.csv/.png``).

A mixin of :class:`evolution.experiments.analysis.Analysis`: it reads the sweep's
``data``, writes into ``out`` and adds to ``summary``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from evolution.experiments.chunk import unpack
from evolution.experiments.configs import BASE_CP, BASE_MP
from evolution.trainer import EvolveConfig
from pursuit_common import stats
from pursuit_common.atomic import atomic_savefig, atomic_write_csv


class ReplayReports:
    """``write_phases`` and ``write_robustness`` of a sweep's :class:`Analysis`."""

    data: dict[str, Any]
    out: Path
    summary: dict[str, Any]
    phase_episodes: int
    robust_ks: Any
    robust_episodes: int
    settings: dict[str, Any]

    def write_phases(self, criteria: Any = None, seed: int = 12345) -> None:
        """Classify replayed episodes of every snapshot team; ``phases.csv/.png``."""
        from evolution.experiments.phases import PHASES, PhaseCriteria, classify
        from evolution.experiments.replay import replay_teams

        criteria = criteria or PhaseCriteria()
        rows = []
        per_config = {}
        for name, d in self.data.items():
            cfg = EvolveConfig.from_dict(d["config"])
            env, spec = cfg.env_config(), cfg.network
            teams = unpack(d["snap_teams"], d["genome_bits"])  # (R, S, T, L)
            gens = d["snap_generations"]
            r, n_snap = teams.shape[:2]
            e = self.phase_episodes
            flat = teams.reshape(r * n_snap, *teams.shape[2:])
            feats = []
            step = max(1, 4096 // e)  # worlds per replay batch
            for lo in range(0, len(flat), step):
                tr = replay_teams(flat[lo:lo + step], e, seed, env, spec)
                feats.append(classify(tr, criteria))
            phase = np.concatenate([f.phase for f in feats]).reshape(r, n_snap, e)
            looped = np.concatenate([f.looped for f in feats]).reshape(r, n_snap, e)
            appr = np.concatenate([f.approach for f in feats]).reshape(r, n_snap, e)
            hold = np.concatenate([f.hold for f in feats]).reshape(r, n_snap, e)
            shares = np.zeros((len(gens), 3))
            loops2 = np.zeros(len(gens))
            for si, g in enumerate(gens):
                st, lp = phase[:, si].ravel(), looped[:, si].ravel()
                shares[si] = [(st == k).mean() for k in (1, 2, 3)]
                s2 = st == 2
                loops2[si] = lp[s2].mean() if s2.any() else 0.0
                rows.append({"config": name, "generation": int(g), "episodes": int(st.size),
                             **{f"phase{k}_share": round(float(shares[si, k - 1]), 4)
                                for k in (1, 2, 3)},
                             "phase2_looping_share": round(float(loops2[si]), 4),
                             "looping_share_all": round(float(lp.mean()), 4),
                             "mean_d4_second_half": round(float(appr[:, si].mean()), 4),
                             "mean_hold": round(float(hold[:, si].mean()), 4)})
            per_config[name] = (gens, shares, loops2)
        _write_csv(self.out / "phases.csv", rows)
        self.summary["phases"] = {
            "criteria": {"approach_d4": criteria.approach_d4, "hold_steps": criteria.hold_steps,
                         "loop_radius": criteria.loop_radius, "loop_share": criteria.loop_share},
            "episodes_per_snapshot_team": self.phase_episodes,
            "final": {n: {"phase_shares": per_config[n][1][-1].round(4).tolist(),
                          "phase2_looping": round(float(per_config[n][2][-1]), 4)}
                      for n in per_config},
        }
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        names = list(per_config)
        ncol = min(4, len(names))
        nrow = math.ceil(len(names) / ncol)
        fig, axes = plt.subplots(nrow, ncol, figsize=(3.6 * ncol, 2.9 * nrow), squeeze=False,
                                 sharex=True, sharey=True)
        colors = ("#bbbbbb", "#f0a030", "#2070c0")
        for ax, name in zip(axes.flat, names):
            gens, shares, loops2 = per_config[name]
            ax.stackplot(gens, 100 * shares.T, colors=colors, labels=PHASES, alpha=0.9)
            ax.plot(gens, 100 * shares[:, 0] + 100 * shares[:, 1] * loops2, "k--", lw=0.9,
                    label="phase 2 below this line: looping")
            ax.set_title(name, fontsize=9)
            ax.set_ylim(0, 100)
            ax.grid(alpha=0.3)
        for ax in axes.flat[len(names):]:
            ax.axis("off")
        for ax in axes[-1]:
            ax.set_xlabel("generation")
        for ax in axes[:, 0]:
            ax.set_ylabel("episodes (%)")
        axes.flat[0].legend(fontsize=7, loc="center right")
        fig.suptitle(f"behaviour phases of each run's best team ({self._scale_note()}, "
                     f"{self.phase_episodes} episodes per team)")
        _save(fig, self.out / "phases.png")

    # -- robustness ---------------------------------------------------------------
    def write_robustness(self, seed: int = 777) -> None:
        """Final teams with k robots frozen; ``robustness.csv/.png``."""
        from evolution.experiments.robustness import measure, scripted_team

        rows = []
        curves = {}
        first_cfg = None
        for name, d in self.data.items():
            cfg = EvolveConfig.from_dict(d["config"])
            first_cfg = first_cfg or cfg
            env, spec = cfg.env_config(), cfg.network
            teams = unpack(d["best_team"], d["genome_bits"])  # (R, T, L)
            cap = np.zeros((len(teams), len(self.robust_ks)))
            steps = np.zeros_like(cap)
            rew = np.zeros_like(cap)
            for r, team in enumerate(teams):
                res = measure(team, env, spec, self.robust_ks, self.robust_episodes, seed)
                cap[r], steps[r], rew[r] = (res.captured.mean(axis=1),
                                            res.captured_steps.mean(axis=1),
                                            res.team_reward.mean(axis=1))
            curves[name] = (stats.mean_ci(cap), stats.mean_ci(rew))
            for j, k in enumerate(self.robust_ks):
                rows.append(_robust_row(name, k, len(teams), cap[:, j], steps[:, j], rew[:, j]))
        # A hand-made reference team shows what the measurement sees on a team that captures.
        if first_cfg is not None:
            env, spec = first_cfg.env_config(), first_cfg.network
            res = measure(scripted_team(spec), env, spec, self.robust_ks,
                          self.robust_episodes * 10, seed)
            cap = res.captured.astype(np.float64)
            rew = res.team_reward
            for j, k in enumerate(self.robust_ks):
                rows.append(_robust_row("scripted-reference", k, 1, cap[j][None].mean(axis=1),
                                        res.captured_steps[j][None].mean(axis=1),
                                        rew[j][None].mean(axis=1), episodes=cap[j], rewards=rew[j]))
            curves["scripted reference (hand-made)"] = (stats.mean_ci(cap.T), stats.mean_ci(rew.T))
        _write_csv(self.out / "robustness.csv", rows)
        self.summary["robustness"] = {"episodes_per_k": self.robust_episodes,
                                      "ks": list(self.robust_ks), "rows": rows}
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.2))
        ks = np.array(self.robust_ks)
        shown = [n for n in curves if n in self.settings and self.settings[n].cp == BASE_CP
                 and self.settings[n].mp == BASE_MP] or [n for n in curves if n in self.settings]
        shown += [n for n in curves if n not in self.settings]
        for name in shown:
            (cm, clo, chi), (rm, rlo, rhi) = curves[name]
            clo, chi = np.clip(clo, 0, 1), np.clip(chi, 0, 1)
            style = "k--" if name.startswith("scripted") else "-"
            line, = a1.plot(ks, 100 * cm, style, marker="o", ms=3, label=name, lw=1.2)
            a1.fill_between(ks, 100 * clo, 100 * chi, color=line.get_color(), alpha=0.15, lw=0)
            line, = a2.plot(ks, rm, style, marker="o", ms=3, label=name, lw=1.2)
            a2.fill_between(ks, rlo, rhi, color=line.get_color(), alpha=0.15, lw=0)
        a1.set_ylabel("episodes with a capture (%)")
        a2.set_ylabel("team reward")
        for ax in (a1, a2):
            ax.set_xlabel("robots frozen (always EAT)")
            ax.grid(alpha=0.3)
        a2.legend(fontsize=7, ncol=1, loc="best")
        fig.suptitle(f"Robustness of each run's final best team ({self.robust_episodes} episodes "
                     f"per k; {self._scale_note()}; all configurations in robustness.csv)",
                     fontsize=10)
        _save(fig, self.out / "robustness.png")

    # -- all ----------------------------------------------------------------------


def _robust_row(name: str, k: int, teams: int, cap: np.ndarray, steps: np.ndarray,
                rew: np.ndarray, episodes: np.ndarray | None = None,
                rewards: np.ndarray | None = None) -> dict[str, Any]:
    """One CSV row; CIs over teams (runs), or over episodes for a single team."""
    c = np.clip(stats.mean_ci(episodes if episodes is not None else cap), 0.0, 1.0)
    r = stats.mean_ci(rewards if rewards is not None else rew)
    return {"config": name, "k_frozen": int(k), "teams": teams,
            "capture_rate": round(float(c[0]), 4), "capture_rate_lo": round(float(c[1]), 4),
            "capture_rate_hi": round(float(c[2]), 4),
            "captured_steps": round(float(np.mean(steps)), 4),
            "team_reward": round(float(r[0]), 3), "team_reward_lo": round(float(r[1]), 3),
            "team_reward_hi": round(float(r[2]), 3)}


def _save(fig: Any, path: Path) -> str:
    import matplotlib.pyplot as plt

    fig.tight_layout()
    atomic_savefig(fig, path, dpi=110)
    plt.close(fig)
    return path.name


def _write_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    atomic_write_csv(path, rows)
