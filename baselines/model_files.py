"""Loading saved Stable-Baselines3 models without running code from the file.

An SB3 ``.zip`` holds a ``data`` JSON whose non-JSON entries (the policy class,
the spaces, schedules, buffers ...) are *pickled* (``":serialized:"``), and
SB3's ``load`` unpickles them: a crafted zip runs whatever code it likes the
moment it is loaded. The weights (``policy.pth``) are safe: SB3 reads them
with ``torch.load(weights_only=True)``.

:func:`safe_load` never unpickles: every entry of ``data`` that carries a
``":serialized:"`` field is replaced (SB3's ``custom_objects``) by an object
rebuilt from the project's sidecar ``model.json`` (plain JSON: algorithm,
game config, hyper-parameters), so only the JSON values and the weights come
from the zip. A zip without a sidecar is refused unless ``trust=True``; then
SB3's own ``load`` runs, pickles included -- only for files you made yourself.
"""

from __future__ import annotations

import zipfile
from pathlib import Path
from typing import Any

import numpy as np

#: What ``--trust-model`` says in errors and help.
TRUST_HINT = ("pass --trust-model (trust_model=True) to load it with Stable-Baselines3's own "
              "loader, which runs the file's pickled code; only for files you made yourself")


#: Largest entry of a model zip read back (uncompressed bytes): the ``data`` JSON, then
#: any other (the weights); checked from the zip's directory before anything is read.
MAX_DATA_ENTRY, MAX_ZIP_ENTRY = 16 * 2**20, 1 * 2**30


def check_zip_entries(path: str | Path) -> None:
    """Refuse a zip with an entry above the size caps before reading any entry."""
    try:
        with zipfile.ZipFile(path) as z:
            infos = z.infolist()
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise ValueError(f"{path} is not a saved Stable-Baselines3 model: {exc}") from None
    for info in infos:
        cap = MAX_DATA_ENTRY if info.filename == "data" else MAX_ZIP_ENTRY
        if info.file_size > cap:
            raise ValueError(f"{path}: zip entry {info.filename!r} is {info.file_size} bytes "
                             f"uncompressed, above the {cap}-byte limit")


def serialized_keys(path: str | Path) -> list[str]:
    """The entries of the zip's ``data`` JSON that SB3 would unpickle (``":serialized:"``)."""
    from pursuit_common.schema import loads

    check_zip_entries(path)
    try:
        with zipfile.ZipFile(path) as z:
            data = loads(z.read("data"), f"{path}: data")
    except (OSError, KeyError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise ValueError(f"{path} is not a saved Stable-Baselines3 model: {exc}") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path} is not a saved Stable-Baselines3 model: its data is not an object")
    return sorted(k for k, v in data.items() if isinstance(v, dict) and ":serialized:" in v)


def _train_freq(value: Any) -> Any:
    """DQN's ``train_freq`` from the sidecar: an int, or ``[n, "step" | "episode"]``."""
    if isinstance(value, int) and not isinstance(value, bool) and value >= 1:
        return value
    if (isinstance(value, list | tuple) and len(value) == 2 and isinstance(value[0], int)
            and value[0] >= 1 and value[1] in ("step", "episode")):
        return (int(value[0]), str(value[1]))
    raise ValueError(f"sidecar train_freq must be an integer >= 1 or [n, 'step'|'episode'], "
                     f"got {value!r}")


def rebuilt_objects(algo: str, meta: dict[str, Any]) -> dict[str, Any]:
    """SB3 ``custom_objects`` rebuilt from the sidecar: spaces, policy class and kwargs.

    Schedules and rollout buffers are set to values that SB3 rebuilds (or does
    not need) when a model is only used to act.
    """
    from gymnasium import spaces
    from stable_baselines3 import DQN, PPO

    from pursuit_env.config import PursuitConfig

    cfg = PursuitConfig.from_dict(meta["config"]) if "config" in meta else PursuitConfig()
    cls = {"ppo": PPO, "dqn": DQN}[algo]
    hp = meta.get("hyperparameters", {}) if isinstance(meta.get("hyperparameters"), dict) else {}
    arch = hp.get("net_arch", [64, 64])
    if not (isinstance(arch, list) and all(isinstance(x, int) and 0 < x <= 1 << 16 for x in arch)):
        raise ValueError(f"sidecar net_arch must be a list of positive integers, got {arch!r}")
    lr = hp.get("learning_rate", 3e-4)
    lr = float(lr) if isinstance(lr, int | float) and not isinstance(lr, bool) else 3e-4
    from baselines.policies import POLICY_INPUTS, policy_kwargs

    inputs = hp.get("policy_inputs", "all")
    if inputs not in POLICY_INPUTS:
        raise ValueError(f"sidecar policy_inputs must be one of {POLICY_INPUTS}, got {inputs!r}")
    return {
        "policy_class": cls.policy_aliases["MlpPolicy"],
        # The toolkit's own policy classes only (baselines.policies), never one named by the file.
        "policy_kwargs": policy_kwargs(list(arch), inputs, cfg.n_sensor_bits),
        "observation_space": spaces.Box(0.0, 1.0, (cfg.obs_dim,), np.float32),
        "action_space": spaces.Discrete(5),
        "learning_rate": lr,
        "lr_schedule": None,          # rebuilt by _setup_model from learning_rate
        "clip_range": 0.2,            # PPO: only used by training
        "clip_range_vf": None,
        "exploration_schedule": None,  # DQN: rebuilt by _setup_model
        "train_freq": _train_freq(hp.get("train_freq", 1)),  # DQN: converted by _setup_model
        "_last_obs": None,
        "_last_episode_starts": None,
        "_last_original_obs": None,
        "ep_info_buffer": None,
        "ep_success_buffer": None,
        "rollout_buffer_class": None,
        "rollout_buffer_kwargs": {},
        "replay_buffer_class": None,
        "replay_buffer_kwargs": {},
        "_logger": None,
        "env": None,
    }


def safe_load(path: str | Path, meta: dict[str, Any], trust: bool = False) -> Any:
    """Load the SB3 model at ``path`` (a ``.zip``) described by the sidecar ``meta``.

    With a sidecar, every pickled entry is replaced and never unpickled (an
    entry the sidecar cannot rebuild is refused). Without one, the zip is
    refused unless ``trust``; with ``trust`` SB3 tries PPO then DQN.
    """
    from stable_baselines3 import DQN, PPO

    classes = {"ppo": PPO, "dqn": DQN}
    serialized_keys(path)  # entry sizes capped, data's JSON depth bounded, before SB3 reads it
    if "algo" not in meta:
        if not trust:
            raise ValueError(f"{path} has no model.json sidecar, so it may not be a model this "
                             f"toolkit trained; {TRUST_HINT}")
        errors = []
        for algo, cls in classes.items():
            try:
                return cls.load(path, device="cpu"), {"algo": algo}
            except Exception as exc:  # noqa: BLE001 - try the next algorithm
                errors.append(f"{algo}: {exc}")
        raise ValueError(f"{path} is not a saved PPO or DQN model ({'; '.join(errors)})")
    algo = meta["algo"]
    if algo not in classes:
        raise ValueError(f"{path}: sidecar algo must be one of {tuple(classes)}, got {algo!r}")
    if trust:
        return classes[algo].load(path, device="cpu"), meta
    custom = rebuilt_objects(algo, meta)
    left = [k for k in serialized_keys(path) if k not in custom]
    if left:
        raise ValueError(f"{path} holds pickled entries this toolkit does not rebuild ({left}); "
                         f"{TRUST_HINT}")
    try:
        model = classes[algo].load(path, device="cpu", custom_objects=custom)
    except Exception as exc:  # noqa: BLE001 - a foreign or damaged zip: one error
        raise ValueError(f"{path} is not a loadable {algo.upper()} model: {exc}") from None
    return model, meta


#: Bytes a ``.npy`` entry may hold beyond its data (its header; numpy pads it to 64 bytes,
#: and version 2/3 headers are at most 4 GiB in theory but a few hundred bytes in fact).
NPY_HEADER_SLACK = 1 << 16


def check_npz_arrays(path: str | Path, want: dict[str, tuple[tuple[int, ...], str]]) -> None:
    """Refuse a weights ``.npz`` unless it holds exactly the arrays ``want`` (name ->
    (shape, dtype)), each entry no larger than that array needs, before any array is read.

    The zip's directory gives each entry's uncompressed size and each ``.npy`` header
    its shape and dtype: a forged entry of 3 GiB is refused from those few bytes,
    never decompressed.
    """
    path = Path(path)
    try:
        with zipfile.ZipFile(path) as z:
            infos = {i.filename[:-4] if i.filename.endswith(".npy") else i.filename: i
                     for i in z.infolist()}
            if sorted(infos) != sorted(want):
                raise ValueError(f"{path}: holds arrays {sorted(infos)}, the sidecar describes "
                                 f"{sorted(want)}")
            for name, (shape, dtype) in want.items():
                info = infos[name]
                need = int(np.prod(shape, dtype=np.int64)) * np.dtype(dtype).itemsize
                if info.file_size > need + NPY_HEADER_SLACK:
                    raise ValueError(f"{path}: entry {name} is {info.file_size:,} bytes; "
                                     f"{dtype} {shape} needs {need:,}")
                with z.open(info) as f:
                    version = np.lib.format.read_magic(f)
                    header = (np.lib.format.read_array_header_1_0(f) if version == (1, 0)
                              else np.lib.format.read_array_header_2_0(f))
                got_shape, fortran, got_dtype = header
                if tuple(got_shape) != tuple(shape) or got_dtype != np.dtype(dtype):
                    raise ValueError(f"{path}: {name} must be {dtype} {tuple(shape)}, got "
                                     f"{got_dtype} {tuple(got_shape)}")
    except ValueError:
        raise
    except Exception as exc:  # noqa: BLE001 - a damaged or foreign archive: one line
        raise ValueError(f"{path}: not a readable weights archive ({type(exc).__name__}: "
                         f"{exc})") from None
