"""What a run leaves behind for people: the reward curve, the best team's episode
as an animated GIF (the paper's Fig. 12), and drawings of decoded networks.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from evolution import layout as K
from evolution.network import NetworkSpec, decode
from evolution.teams import EvolvedTeam
from pursuit_common.atomic import atomic_savefig, atomic_write
from pursuit_env import render
from pursuit_env.config import PursuitConfig
from pursuit_env.core import BatchedPursuit
from pursuit_env.evaluate import TeamPolicy

#: A team's replay episodes (``best_episode.gif``) start from its seed plus this offset,
#: away from the seeds of its training episodes.
REPLAY_OFFSET = 1_000_003


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def moving_average(x: np.ndarray, window: int) -> np.ndarray:
    """Trailing moving average (shorter windows at the start)."""
    x = np.asarray(x, np.float64)
    c = np.cumsum(np.insert(x, 0, 0.0))
    idx = np.arange(1, len(x) + 1)
    lo = np.maximum(0, idx - window)
    return (c[idx] - c[lo]) / (idx - lo)


def plot_reward(metrics: np.ndarray, path: str | Path, title: str = "",
                marks: list[tuple[int, str]] | None = None) -> None:
    """``reward.png``: team reward per generation with a moving average, and capture rate.

    ``metrics`` is (G, 6) in ``trainer.METRIC_COLUMNS`` order. ``marks``:
    ``(generation, label)`` of curriculum stage changes
    (:func:`evolution.curriculum.stage_marks`), drawn as labelled vertical lines.
    """
    plt = _plt()
    g = np.arange(1, len(metrics) + 1)
    win = max(1, len(metrics) // 50)
    fig, ax = plt.subplots(figsize=(8, 4.5))
    ax.plot(g, metrics[:, 0], color="tab:blue", alpha=0.25, lw=0.6, label="team reward")
    ax.plot(g, moving_average(metrics[:, 0], win), color="tab:blue", lw=2,
            label=f"moving average ({win} gen.)")
    ax.set_xlabel("generation")
    ax.set_ylabel("team reward per episode")
    ax2 = ax.twinx()
    ax2.plot(g, moving_average(metrics[:, 5], win), color="tab:red", lw=1.5,
             label="capture rate (moving avg.)")
    ax2.set_ylabel("fraction of episodes with a capture", color="tab:red")
    ax2.set_ylim(0, 1)
    for gen, label in marks or ():
        # A stage change moves the game and the fitness, so the curve may jump there.
        ax.axvline(gen + 0.5, color="0.35", ls="--", lw=1)
        ax.annotate(f"from gen. {gen + 1}: {label}", xy=(gen + 0.5, 1.0),
                    xycoords=("data", "axes fraction"), xytext=(3, -3),
                    textcoords="offset points", ha="left", va="top", fontsize=7, color="0.25",
                    rotation=90)
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, loc="upper left", fontsize=8)
    ax.set_title(title or "evolution")
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=100)
    plt.close(fig)


def record_episode(policy: TeamPolicy, env: PursuitConfig, seed: int, world: int = 0) -> list:
    """Play episode ``world`` of ``seed``; return the state after reset and after each step."""
    core = BatchedPursuit(env)
    state = core.reset(seed=seed, n_worlds=1, world_offset=world)
    frames = [state.copy()]
    for _ in range(env.max_cycles):
        state, out = core.step(state, policy(core.observe(state), state), inplace=True)
        frames.append(state.copy())
        if out.terminated[0]:
            break
    return frames


def animate_episode(policy: TeamPolicy, env: PursuitConfig, path: str | Path, seed: int = 0,
                    candidates: int = 10, cell: int = 28) -> dict:
    """Animate the best of ``candidates`` episodes as a GIF (frames ``time t``); return its metrics.

    "Best" is the most captured steps, then the highest team reward.
    """
    from PIL import Image, ImageDraw

    episodes = [record_episode(policy, env, seed, w) for w in range(candidates)]
    frames = max(episodes, key=lambda f: (int(f[-1].captured_steps[0]), float(f[-1].team_reward[0])))
    images = []
    for s in frames:
        img = Image.fromarray(render.rgb_array(s, 0, cell))
        canvas = Image.new("RGB", (img.width, img.height + 18), (255, 255, 255))
        canvas.paste(img, (0, 18))
        label = f"time {int(s.t[0])}  reward {s.team_reward[0]:g}"
        if s.encircled[0].any():
            label += "  ENCIRCLED"
        ImageDraw.Draw(canvas).text((4, 3), label, fill=(0, 0, 0))
        images.append(canvas)
    atomic_write(path, "wb", lambda f: images[0].save(f, format="GIF", save_all=True,
                                                     append_images=images[1:], duration=400,
                                                     loop=0))
    last = frames[-1]
    return {"team_reward": float(last.team_reward[0]),
            "captured_steps": int(last.captured_steps[0]),
            "capture_events": int(last.capture_events[0])}


def animate_team(team: EvolvedTeam, path: str | Path) -> dict:
    """``best_episode.gif`` of an evolved team: :func:`animate_episode` on its own game from
    its replay seed (its seed + :data:`REPLAY_OFFSET`)."""
    return animate_episode(team, team.env, path, seed=team.seed + REPLAY_OFFSET)


def node_labels(env: PursuitConfig) -> list[str]:
    """Names of the 59 nodes: sensor bits, hidden units, actions, bias."""
    r = env.sensor_range
    dirs = ("L", "R", "U", "D")
    sensors = [f"{kind}{d}{k}" for kind in ("pred", "prey") for d in dirs for k in range(1, r + 1)]
    inputs = (sensors + [s + "'" for s in sensors])[: K.N_INPUT]
    inputs += [f"in{i}" for i in range(len(inputs), K.N_INPUT)]
    hidden = [f"h{i}" for i in range(K.N_HIDDEN)]
    outputs = ["EAT", "left", "right", "up", "down"]
    return inputs + hidden + outputs + ["bias"]


def draw_network(genome: np.ndarray, spec: NetworkSpec, env: PursuitConfig, path: str | Path,
                 title: str = "") -> int:
    """Draw one decoded network to PNG; return its number of edges.

    Nodes by layer (inputs, hidden, outputs); edges blue for positive, red for
    negative weights, width by |weight|; nodes that no edge touches are faded.
    """
    plt = _plt()
    nets = decode(np.asarray(genome, np.uint8)[None], spec, fold_copy=False)
    m = nets.matrix(0)
    used = (np.abs(m).sum(axis=0) + np.abs(m).sum(axis=1)) > 0
    labels = node_labels(env)
    pos = {}
    n_in = K.N_INPUT + (1 if spec.bias else 0)
    for i in range(K.N_INPUT):
        pos[i] = (0.0, 1 - i / (n_in - 1))
    if spec.bias:
        pos[K.BIAS] = (0.0, 0.0)
    for j in range(K.N_HIDDEN):
        pos[K.HIDDEN0 + j] = (1.0 + 0.25 * (j % 2), 1 - j / (K.N_HIDDEN - 1))
    for j in range(K.N_OUTPUT):
        pos[K.OUTPUT0 + j] = (2.5, 0.85 - j * 0.175)
    fig, ax = plt.subplots(figsize=(9, 10))
    wmax = np.abs(m).max() or 1.0
    src, dst = np.nonzero(m)
    for f, t in zip(src, dst):
        (x0, y0), (x1, y1) = pos[f], pos[t]
        ax.plot([x0, x1], [y0, y1], color="tab:blue" if m[f, t] > 0 else "tab:red",
                lw=0.5 + 3.5 * abs(m[f, t]) / wmax, alpha=0.7, zorder=1)
    for node, (x, y) in pos.items():
        alpha = 1.0 if used[node] else 0.15
        ax.scatter([x], [y], s=120, color="black" if node >= K.OUTPUT0 else "grey",
                   alpha=alpha, zorder=2)
        ha = "right" if x == 0 else "left"
        ax.text(x + (-0.05 if x == 0 else 0.05), y, labels[node], fontsize=7, va="center",
                ha=ha, alpha=alpha)
    ax.set_xlim(-0.6, 3.0)
    ax.set_axis_off()
    ax.set_title(title or f"decoded network: {len(src)} edges "
                 f"(blue +, red -, width |w|, faded = unused)")
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=100)
    plt.close(fig)
    return int(len(src))
