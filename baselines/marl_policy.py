"""A trained MARL policy as plain arrays: saved, loaded and played without torch.

The shared policy of the MARL trainers (``baselines.marl``) is a
multi-layer perceptron from one predator's observation to five action scores
(logits for MAPPO / IPPO / MASAC / ISAC, Q-values for QMIX / VDN / IQL). It is saved as two files in the
model folder:

- ``model.npz``: the weights only, ``w0, b0, w1, b1, ...`` (float32), read with
  ``allow_pickle=False``: nothing in it can run code;
- ``model.json``: the sidecar describing the network (``format``, ``algo``,
  ``layers`` (the sizes), ``activation``, ``act`` (``"sample"`` or
  ``"argmax"``), the game it was trained for, the training cost) and the
  SHA-256 of ``model.npz``.

:func:`load_policy` checks the sidecar field by field and the weights against it
(hash, count, shapes, finite values) and refuses, with one line naming what is
wrong, a folder whose sidecar is missing, altered or foreign. :class:`MarlTeam`
plays the network as a team policy: every predator of every world in one
matrix product per layer. ``act="sample"`` draws each action from the softmax
of the scores with a hash of the team's seed, the world's generator state, the
step and the predator index (as the scripted teams do), so episode ``e`` plays
the same whatever the batch size; ``"argmax"`` takes the best score.
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from baselines import marl_algorithms
from pursuit_common.atomic import atomic_write
from pursuit_env.config import PursuitConfig
from pursuit_env.core import WorldState
from pursuit_env.rng import GOLDEN, M2, mix_array

FORMAT = "pursuit-marl-policy"
VERSION = 1
ALGOS = marl_algorithms.ALGOS
ACTIVATIONS = ("tanh", "relu")
ACTS = ("sample", "argmax")
SIDECAR_KEYS = {"format", "version", "algo", "layers", "activation", "act", "config",
                "weights_sha256", "training"}
MAX_LAYERS = 16
MAX_WIDTH = 4096
MAX_SIDECAR_BYTES = 1 << 20


class ModelFileError(ValueError):
    """A model folder that is not a valid saved MARL policy (one line: what is wrong)."""


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def save_policy(folder: str | Path, weights: list[np.ndarray], *, algo: str, activation: str,
                act: str, config: PursuitConfig, training: dict[str, Any] | None = None) -> Path:
    """Write ``model.npz`` and ``model.json`` into ``folder`` (weights first, sidecar last).

    ``weights`` alternates matrices ``(out, in)`` and biases ``(out,)``.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    arrays = {f"{'w' if k % 2 == 0 else 'b'}{k // 2}": np.ascontiguousarray(w, np.float32)
              for k, w in enumerate(weights)}
    atomic_write(folder / "model.npz", "wb", lambda f: np.savez(f, **arrays))
    layers = [int(weights[0].shape[1])] + [int(w.shape[0]) for w in weights[0::2]]
    meta = {"format": FORMAT, "version": VERSION, "algo": algo, "layers": layers,
            "activation": activation, "act": act, "config": config.to_dict(),
            "weights_sha256": _sha256(folder / "model.npz"), "training": dict(training or {})}
    check_sidecar(meta, folder / "model.json")
    text = json.dumps(meta, indent=2).encode()
    atomic_write(folder / "model.json", "wb", lambda f: f.write(text))
    return folder


def is_marl_model(path: str | Path) -> bool:
    """Whether ``path`` is meant as a saved MARL policy: a folder (or its ``model.json``)
    whose sidecar names this format, or a folder with a ``model.npz`` and no other model
    (then :func:`load_weights` says what is missing)."""
    p = Path(path)
    folder = p.parent if p.name in ("model.json", "model.npz") else p
    if not folder.is_dir():
        return False
    if (folder / "model.npz").is_file() and not (folder / "model.zip").exists():
        return True  # weights of this format: load_weights says what else is wrong
    side = folder / "model.json"
    if side.is_file():
        try:
            with open(side, "rb") as f:
                head = f.read(4096)
        except OSError:
            return False
        return f'"format": "{FORMAT}"'.encode() in head
    return False


def _int(meta: dict[str, Any], key: str, lo: int, hi: int, where: Path) -> int:
    v = meta[key]
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise ModelFileError(f"{where}: sidecar {key} must be an integer in {lo}..{hi}, got {v!r}")
    return v


def check_sidecar(meta: Any, where: Path) -> dict[str, Any]:
    """Validate a sidecar dict field by field; returns it. Raises :class:`ModelFileError`."""
    if not isinstance(meta, dict):
        raise ModelFileError(f"{where}: the sidecar must be a JSON object")
    missing = sorted(SIDECAR_KEYS - set(meta))
    unknown = sorted(set(meta) - SIDECAR_KEYS)
    if missing or unknown:
        raise ModelFileError(f"{where}: sidecar keys must be {sorted(SIDECAR_KEYS)}; "
                             f"missing {missing}, unknown {unknown}")
    if meta["format"] != FORMAT:
        raise ModelFileError(f"{where}: sidecar format must be {FORMAT!r}, got {meta['format']!r}")
    _int(meta, "version", VERSION, VERSION, where)
    for key, allowed in (("algo", ALGOS), ("activation", ACTIVATIONS), ("act", ACTS)):
        if meta[key] not in allowed:
            raise ModelFileError(f"{where}: sidecar {key} must be one of {allowed}, got {meta[key]!r}")
    layers = meta["layers"]
    if (not isinstance(layers, list) or not 2 <= len(layers) <= MAX_LAYERS
            or any(isinstance(x, bool) or not isinstance(x, int) or not 1 <= x <= MAX_WIDTH
                   for x in layers)):
        raise ModelFileError(f"{where}: sidecar layers must be a list of 2..{MAX_LAYERS} integers "
                             f"in 1..{MAX_WIDTH}, got {layers!r}")
    if layers[-1] != 5:
        raise ModelFileError(f"{where}: the network must end in 5 action scores, got {layers[-1]}")
    if not isinstance(meta["config"], dict):
        raise ModelFileError(f"{where}: sidecar config must be an object of game options")
    try:
        cfg = PursuitConfig.from_dict(meta["config"])
    except (TypeError, ValueError) as exc:
        raise ModelFileError(f"{where}: sidecar config: {exc}") from None
    if cfg.obs_dim != layers[0]:
        raise ModelFileError(f"{where}: the network reads {layers[0]} inputs but its game gives "
                             f"{cfg.obs_dim}")
    sha = meta["weights_sha256"]
    if not isinstance(sha, str) or len(sha) != 64 or any(c not in "0123456789abcdef" for c in sha):
        raise ModelFileError(f"{where}: sidecar weights_sha256 must be 64 hex digits")
    if not isinstance(meta["training"], dict):
        raise ModelFileError(f"{where}: sidecar training must be an object")
    return meta


def _read_sidecar(side: Path) -> dict[str, Any]:
    try:
        size = side.stat().st_size
        if size > MAX_SIDECAR_BYTES:
            raise ModelFileError(f"{side}: the sidecar is {size:,} bytes; at most "
                                 f"{MAX_SIDECAR_BYTES:,} are read")
        text = side.read_text()
    except OSError as exc:
        raise ModelFileError(f"{side}: cannot read the sidecar ({exc.strerror or exc})") from None
    except UnicodeDecodeError:
        raise ModelFileError(f"{side}: the sidecar is not UTF-8 text") from None
    try:
        return json.loads(text)
    except (ValueError, RecursionError) as exc:  # RecursionError: absurdly nested JSON
        raise ModelFileError(f"{side}: the sidecar is not valid JSON ({type(exc).__name__})") from None


def load_weights(folder: str | Path) -> tuple[list[np.ndarray], dict[str, Any]]:
    """The checked weights and sidecar of a saved policy folder (see the module docstring)."""
    folder = Path(folder)
    if folder.name == "model.json":
        folder = folder.parent
    side, npz = folder / "model.json", folder / "model.npz"
    if not side.is_file():
        raise ModelFileError(f"{folder}: no model.json sidecar; a MARL model is its weights "
                             "(model.npz) and the sidecar that describes them")
    meta = check_sidecar(_read_sidecar(side), side)
    if not npz.is_file():
        raise ModelFileError(f"{folder}: model.npz is missing")
    layers = meta["layers"]
    want = []
    for k in range(len(layers) - 1):
        want += [(f"w{k}", (layers[k + 1], layers[k])), (f"b{k}", (layers[k + 1],))]
    if _sha256(npz) != meta["weights_sha256"]:
        raise ModelFileError(f"{npz}: its SHA-256 does not match the sidecar (altered or foreign "
                             "weights)")
    from baselines.model_files import check_npz_arrays

    try:  # from the zip directory and the .npy headers, before any array is read
        check_npz_arrays(npz, {n: (shape, "float32") for n, shape in want})
    except ValueError as exc:
        raise ModelFileError(str(exc)) from None
    try:
        with np.load(npz, allow_pickle=False) as z:
            names = sorted(z.files)
            if names != sorted(n for n, _ in want):
                raise ModelFileError(f"{npz}: holds arrays {names}, the sidecar describes "
                                     f"{sorted(n for n, _ in want)}")
            weights = []
            for name, shape in want:
                a = z[name]
                if a.shape != shape or a.dtype != np.float32:
                    raise ModelFileError(f"{npz}: {name} must be float32 {shape}, got {a.dtype} "
                                         f"{a.shape}")
                if not np.isfinite(a).all():
                    raise ModelFileError(f"{npz}: {name} holds non-finite values")
                weights.append(a)
    except ModelFileError:
        raise
    except Exception as exc:  # noqa: BLE001 - a damaged archive: one line
        raise ModelFileError(f"{npz}: not a readable weights archive ({type(exc).__name__}: "
                             f"{exc})") from None
    return weights, meta


class MarlTeam:
    """A saved (or trained) MARL policy as a team policy ``policy(obs, state) -> actions``.

    Args:
        weights: alternating matrices ``(out, in)`` and biases.
        activation: ``"tanh"`` or ``"relu"`` between layers.
        act: ``"sample"`` (softmax draw) or ``"argmax"``.
        seed: seeds the sampled actions.
        meta: the sidecar, kept for labels and costs.
    """

    def __init__(self, weights: list[np.ndarray], activation: str = "tanh", act: str = "sample",
                 seed: int = 0, meta: dict[str, Any] | None = None) -> None:
        if activation not in ACTIVATIONS:
            raise ValueError(f"activation must be one of {ACTIVATIONS}, got {activation!r}")
        if act not in ACTS:
            raise ValueError(f"act must be one of {ACTS}, got {act!r}")
        self.weights = [np.asarray(w, np.float32) for w in weights]
        self.activation = activation
        self.act = act
        self.seed = int(seed)
        self.meta = dict(meta or {})
        self.n_inputs = int(self.weights[0].shape[1])
        self._fallback = np.random.default_rng(self.seed)  # only for calls without a state

    def scores(self, obs: np.ndarray) -> np.ndarray:
        """(B, N, 5) action scores of observations (B, N, D)."""
        x = np.asarray(obs, np.float32)
        last = len(self.weights) // 2 - 1
        for k in range(0, len(self.weights), 2):
            x = x @ self.weights[k].T + self.weights[k + 1]
            if k // 2 < last:
                x = np.tanh(x) if self.activation == "tanh" else np.maximum(x, 0.0)
        return x

    def __call__(self, obs: np.ndarray, state: WorldState | None) -> np.ndarray:
        """The (B, N) actions of every predator of B worlds."""
        obs = np.asarray(obs)
        if obs.ndim != 3 or obs.shape[2] != self.n_inputs:
            raise ValueError(f"obs must be (worlds, predators, {self.n_inputs}), got {obs.shape}")
        s = self.scores(obs)
        if self.act == "argmax":
            return s.argmax(axis=2).astype(np.int64)
        p = np.exp(s - s.max(axis=2, keepdims=True))
        cdf = np.cumsum(p, axis=2)
        u = self._uniforms(obs.shape[0], obs.shape[1], state) * cdf[:, :, -1]
        return np.minimum((cdf < u[:, :, None]).sum(axis=2), 4).astype(np.int64)

    def _uniforms(self, b: int, n: int, state: WorldState | None) -> np.ndarray:
        """(B, N) uniforms in [0, 1): a hash of (seed, world generator, step, predator)."""
        if state is None:
            return self._fallback.random((b, n))
        with np.errstate(over="ignore"):
            key = mix_array(np.uint64(self.seed % 2**63) ^ mix_array(state.rng.astype(np.uint64)))
            t = state.t.astype(np.uint64)[:, None]
            i = np.arange(n, dtype=np.uint64)[None, :]
            z = mix_array(key[:, None] ^ mix_array(t * GOLDEN + i * M2 + np.uint64(3)))
        return (z >> np.uint64(11)).astype(np.float64) / float(1 << 53)


def load_policy(path: str | Path, config: PursuitConfig | None = None, seed: int = 0
                ) -> tuple[MarlTeam, PursuitConfig]:
    """``(team, game)`` of a saved policy; ``config`` (if given) must fit the network."""
    weights, meta = load_weights(path)
    game = PursuitConfig.from_dict(meta["config"])
    if config is not None:
        if config.obs_dim != meta["layers"][0]:
            raise ModelFileError(f"{path}: the network reads {meta['layers'][0]} inputs but the "
                                 f"game asked for gives {config.obs_dim}")
        game = config
    return MarlTeam(weights, meta["activation"], meta["act"], seed, meta), game


def training_cost(path: str | Path) -> dict[str, Any] | None:
    """``env_steps``, ``agent_steps``, ``wall_seconds``, ``cpu_seconds`` from the sidecar."""
    try:
        _, meta = load_weights(path)
    except ModelFileError:
        return None
    t = meta["training"]
    cost = {k: t[k] for k in ("env_steps", "agent_steps", "wall_seconds", "cpu_seconds")
            if isinstance(t.get(k), int | float) and not isinstance(t.get(k), bool)
            and math.isfinite(t[k])}
    return cost or None


__all__ = ["ACTS", "ALGOS", "MarlTeam", "ModelFileError", "check_sidecar", "is_marl_model",
           "load_policy", "load_weights", "save_policy", "training_cost"]
