"""A trained agent's files, read without running code from them (no pickle anywhere).

- Normalization statistics (SB3's ``VecNormalize``) are plain arrays in an ``.npz``
  (``save_normalization``; read with ``allow_pickle=False``): ``obs_mean``/``obs_var``/
  ``obs_count``, ``ret_mean``/``ret_var``/``ret_count``, ``clip_obs``, ``clip_reward``,
  ``epsilon``, ``gamma``, ``norm_obs``, ``norm_reward``.
- SB3 models (``model.zip``) are loaded by ``load_model``: SB3 keeps a few entries of the zip's
  ``data`` as cloudpickles (the policy class, the spaces, learning-rate and clip schedules, the
  rollout state); each of them is replaced through SB3's ``custom_objects`` by an object rebuilt
  here (the class from ``policies.residual.algorithms``, the spaces from their JSON fields, the
  schedules from the hyperparameters), so none is unpickled, and a model with any other pickled
  entry is refused. The weights are read by ``torch.load(weights_only=True)`` (SB3's own call).
- A SAC replay buffer is saved as arrays too (``save_replay_buffer``/``load_replay_buffer``).

What remains trusted: the model's *weights* decide the agent's actions, so a model folder from
someone else is as trusted as their code would be for what it makes the arm do — but opening it
runs nothing.
"""

from __future__ import annotations

import json
import math
import os
import secrets
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from forcetrack.policies.residual.algorithms import RLAlgorithm

NORMALIZATION_KEYS = (
    "obs_mean", "obs_var", "obs_count", "ret_mean", "ret_var", "ret_count", "clip_obs",
    "clip_reward", "epsilon", "gamma", "norm_obs", "norm_reward",
)  # fmt: skip


def temporary_beside(path: Path, suffix: str = ".tmp") -> tuple[int, Path]:
    """An open, new, empty file next to ``path`` (a hidden name) and its path, for a write that
    ends in ``os.replace``. Its mode is the user's umask's (as ``open`` gives), not
    ``mkstemp``'s 0600: a shared run or release folder stays readable to the group."""
    path = Path(path)
    for _ in range(100):
        tmp = path.with_name(f".{path.name}.{secrets.token_hex(4)}{suffix}")
        try:
            return os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666), tmp
        except FileExistsError:
            continue
    raise FileExistsError(f"no free temporary name next to {path}")


def _write_npz(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """``np.savez`` through a temporary file and a rename: never half written."""
    path = Path(path)
    handle, tmp = temporary_beside(path)
    try:
        with os.fdopen(handle, "wb") as stream:
            np.savez(stream, **arrays)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def read_json(path: Path, what: str = "") -> Any:
    """The JSON value of ``path``, or one ``ValueError`` line naming it: missing, a folder, not
    UTF-8, not JSON, nested too deeply (never a ``RecursionError`` or raw errno text)."""
    path = Path(path)
    label = f"{what} {path}".strip()
    if path.is_symlink() and not path.exists():
        raise ValueError(f"{label} is a broken symbolic link")
    if path.exists() and not path.is_file():
        raise ValueError(f"{label} is not a plain file")
    try:
        return json.loads(path.read_bytes().decode("utf-8"))
    except UnicodeDecodeError:
        raise ValueError(f"{label} is not UTF-8 text") from None
    except RecursionError:
        raise ValueError(f"{label} is nested too deeply") from None
    except ValueError as error:
        raise ValueError(f"{label} is not readable JSON: {error}") from None
    except OSError as error:
        raise ValueError(f"{label} cannot be read: {error.strerror or error}") from None


def _read_npz(path: Path, what: str, keys: tuple[str, ...]) -> dict[str, np.ndarray]:
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{what} file {path} does not exist")
    try:
        with np.load(path, allow_pickle=False) as data:
            if not hasattr(data, "files"):
                raise ValueError("it is a single array, not an .npz archive")
            arrays = {key: data[key] for key in data.files}
    except Exception as error:  # a truncated or foreign file: zipfile, ValueError, EOFError, …
        raise ValueError(f"{what} file {path} is not a readable .npz: {error}") from None
    raw = [key for key, value in arrays.items() if not isinstance(value, np.ndarray)]
    if raw:  # a member stored without ``.npy``: np.load hands back its bytes
        raise ValueError(f"{what} file {path}: {raw} are not .npy arrays")
    missing = [key for key in keys if key not in arrays]
    if missing:
        raise ValueError(f"{what} file {path} lacks {missing}")
    return arrays


# ----------------------------------------------------------------------- normalization
def save_normalization(venv: Any, path: str | Path) -> None:
    """The statistics of an SB3 ``VecNormalize`` (Box observations) as plain arrays."""
    obs, ret = venv.obs_rms, venv.ret_rms
    if isinstance(obs, dict):
        raise ValueError("dict observations are not supported by save_normalization")
    _write_npz(
        Path(path),
        {
            "obs_mean": np.asarray(obs.mean, np.float64),
            "obs_var": np.asarray(obs.var, np.float64),
            "obs_count": np.float64(obs.count),
            "ret_mean": np.asarray(ret.mean, np.float64),
            "ret_var": np.asarray(ret.var, np.float64),
            "ret_count": np.float64(ret.count),
            "clip_obs": np.float64(venv.clip_obs),
            "clip_reward": np.float64(venv.clip_reward),
            "epsilon": np.float64(venv.epsilon),
            "gamma": np.float64(venv.gamma),
            "norm_obs": np.bool_(venv.norm_obs),
            "norm_reward": np.bool_(venv.norm_reward),
        },
    )


# The one-number entries of a statistics file and the range each must lie in.
_SCALARS = {
    "obs_count": (0.0, math.inf), "ret_count": (0.0, math.inf), "ret_mean": (-math.inf, math.inf),
    "ret_var": (0.0, math.inf), "clip_obs": (0.0, math.inf), "clip_reward": (0.0, math.inf),
    "epsilon": (0.0, math.inf), "gamma": (0.0, 1.0),
}  # fmt: skip
_POSITIVE = ("clip_obs", "clip_reward", "epsilon")


def read_normalization(path: str | Path) -> dict[str, Any]:
    """The statistics saved by ``save_normalization`` (``ValueError`` naming a bad file and
    key): real, finite numbers of the right shape, variances ≥ 0, clips and ε > 0, flags
    booleans (a string ``"False"`` is not one)."""
    arrays = _read_npz(Path(path), "normalization", NORMALIZATION_KEYS)

    def bad(key: str, why: str) -> ValueError:
        return ValueError(f"normalization file {path}: {key} {why}")

    for key in ("norm_obs", "norm_reward"):
        if arrays[key].shape != () or arrays[key].dtype != np.bool_:
            raise bad(key, f"must be a boolean, got {arrays[key].dtype} {arrays[key].shape}")
    for key in (*_SCALARS, "obs_mean", "obs_var"):
        value = arrays[key]
        if value.dtype.kind not in "fiu":  # complex, strings, objects: not a statistic
            raise bad(key, f"must be real numbers, got {value.dtype}")
        if key in _SCALARS and value.shape != ():
            raise bad(key, f"must be one number, got shape {value.shape}")
        if not np.all(np.isfinite(value)):
            raise bad(key, "must be finite")
    for key, (low, high) in _SCALARS.items():
        value = float(arrays[key].reshape(()))
        if not low <= value <= high or (key in _POSITIVE and value == 0):
            raise bad(
                key, f"must be in {'(' if key in _POSITIVE else '['}{low}, {high}], got {value}"
            )
    mean, var = arrays["obs_mean"], arrays["obs_var"]
    if mean.ndim != 1 or var.shape != mean.shape:
        raise ValueError(f"normalization file {path}: obs_mean/obs_var are not one vector each")
    if not np.all(var >= 0):
        raise bad("obs_var", "has negative entries")
    return {key: arrays[key].astype(np.float64) if key not in ("norm_obs", "norm_reward")
            else arrays[key] for key in NORMALIZATION_KEYS}  # fmt: skip


def restore_normalization(path: str | Path, venv: Any, training: bool = True) -> Any:
    """An SB3 ``VecNormalize`` around ``venv`` with the statistics of ``path``."""
    from stable_baselines3.common.vec_env import VecNormalize

    s = read_normalization(path)
    wrapper = VecNormalize(
        venv, training=training, norm_obs=bool(s["norm_obs"]), norm_reward=bool(s["norm_reward"]),
        clip_obs=float(s["clip_obs"]), clip_reward=float(s["clip_reward"]),
        gamma=float(s["gamma"]), epsilon=float(s["epsilon"]),
    )  # fmt: skip
    if wrapper.obs_rms.mean.shape != s["obs_mean"].shape:
        raise ValueError(
            f"normalization file {path} is for observations of shape {s['obs_mean'].shape}, "
            f"not {wrapper.obs_rms.mean.shape}"
        )
    wrapper.obs_rms.mean, wrapper.obs_rms.var = s["obs_mean"].copy(), s["obs_var"].copy()
    wrapper.obs_rms.count = float(s["obs_count"])
    wrapper.ret_rms.mean, wrapper.ret_rms.var = s["ret_mean"].copy(), s["ret_var"].copy()
    wrapper.ret_rms.count = float(s["ret_count"])
    return wrapper


# ------------------------------------------------------------------------------ SB3 models
# Pickled entries of SB3's ``data`` that are run-time state SB3 rebuilds when it is None.
_STATE = (
    "_last_obs", "_last_episode_starts", "_last_original_obs", "ep_info_buffer",
    "ep_success_buffer", "rollout_buffer_class", "replay_buffer_class",
)  # fmt: skip


def model_data(path: str | Path) -> dict[str, Any]:
    """The JSON ``data`` entry of an SB3 ``model.zip`` (nothing deserialized)."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"model file {path} does not exist")
    try:
        with zipfile.ZipFile(path) as archive:
            data = json.loads(archive.read("data"))
    except RecursionError:
        raise ValueError(f"could not load an SB3 model from {path}: its data is nested too "
                         "deeply") from None  # fmt: skip
    except (zipfile.BadZipFile, KeyError, ValueError, OSError, EOFError) as error:
        raise ValueError(f"could not load an SB3 model from {path}: {error}") from None
    if not isinstance(data, dict):
        raise ValueError(f"could not load an SB3 model from {path}: its data is not an object")
    return data


def _box(entry: Any, name: str, path: Path) -> Any:
    """A ``gymnasium.spaces.Box`` from the JSON fields SB3 writes beside its pickle."""
    from gymnasium import spaces

    try:
        if "spaces.box.Box" not in entry[":type:"]:
            raise ValueError(f"a {entry[':type:']}, not a Box")
        shape = tuple(int(n) for n in entry["_shape"])
        bounds = [
            np.array(entry[key].replace("[", " ").replace("]", " ").split(), dtype=np.float64)
            for key in ("low", "high")
        ]
        dtype = np.dtype(entry["dtype"])
        low, high = (b.reshape(shape).astype(dtype) for b in bounds)
        return spaces.Box(low, high, shape=shape, dtype=dtype)
    except (KeyError, TypeError, ValueError, AttributeError) as error:
        raise ValueError(
            f"model file {path}: its {name} cannot be read as a Box ({error})"
        ) from None


def model_spaces(path: str | Path) -> tuple[Any, Any]:
    """(observation space, action space) of an SB3 model, from the JSON only."""
    data = model_data(path)
    return tuple(_box(data.get(k), k, Path(path)) for k in ("observation_space", "action_space"))


def load_model(
    path: str | Path,
    algo: RLAlgorithm,
    hyperparameters: Any = None,
    env: Any = None,
    model_class: type | None = None,
) -> Any:
    """The SB3 model of ``path`` as ``algo``, with no pickled entry of it executed.

    ``hyperparameters`` (the run's ``algo.config``) give the schedules to continue training
    with; without them (inference) the schedules are constants. ``model_class``: a subclass of
    ``algo``'s class to load it as (the trainer's; default ``algo``'s own). Raises ``ValueError``
    naming the file if it is missing, truncated, of another algorithm or holds a pickled entry we
    do not rebuild.
    """
    path = Path(path)
    if model_class is not None and not issubclass(model_class, algo.sb3()):
        raise TypeError(f"{model_class.__name__} is not a {algo.sb3().__name__} class")
    data = model_data(path)
    saved_policy = data.get("policy_class", {})
    expected = algo.policy_class().__module__
    if isinstance(saved_policy, dict) and saved_policy.get("__module__", expected) != expected:
        raise ValueError(
            f"model file {path} is not a {algo.name} model (its policy is from "
            f"{saved_policy['__module__']})"
        )
    observation_space, action_space = model_spaces(path)
    kwargs = algo.model_kwargs(hyperparameters or algo.config())
    replacements: dict[str, Any] = {
        "policy_class": algo.policy_class(),
        "observation_space": observation_space,
        "action_space": action_space,
        **dict.fromkeys((*_STATE, *algo.run_time_state)),
        # Schedules and other pickled settings (SAC's train_freq): rebuilt from the run's
        # hyperparameters (the table's model_kwargs; defaults for inference, where they play no
        # part); SB3 rebuilds lr_schedule from learning_rate when it sets the model up.
        **{key: _constant(0.0) for key in _SCHEDULES if _pickled(data.get(key))},
        **{k: v for k, v in kwargs.items() if _pickled(data.get(k)) or k in _SCHEDULES},
    }
    if hyperparameters is None:
        replacements.update({k: _constant(0.0) for k in _SCHEDULES if _pickled(data.get(k))})
    pickled = [key for key, value in data.items() if _pickled(value) and key not in replacements]
    if pickled:
        raise ValueError(
            f"model file {path} holds pickled entries {pickled} that cannot be loaded without "
            "running code from the file"
        )
    try:
        return (model_class or algo.sb3()).load(
            str(path), env=env, device="cpu", custom_objects=replacements, force_reset=True
        )
    except Exception as error:  # zipfile.BadZipFile, KeyError, RuntimeError (shapes), …
        if "weights_only" in str(error):  # torch's safe loader refused a pickled object
            # Not torch's advice to pass weights_only=False: for a file from elsewhere, that is
            # exactly what would run its code.
            raise ValueError(
                f"could not load an SB3 model from {path}: its weights (.pth) hold objects other "
                "than tensors, which are refused (loading them could run code from the file)"
            ) from None
        raise ValueError(f"could not load an SB3 model from {path}: {error!r}") from None


_SCHEDULES = ("learning_rate", "lr_schedule", "clip_range", "clip_range_vf")


def _pickled(entry: Any) -> bool:
    """An entry SB3 wrote as a cloudpickle (``{":serialized:": …}``)."""
    return isinstance(entry, dict) and ":serialized:" in entry


def _constant(value: float) -> Callable[[float], float]:
    def schedule(_progress_remaining: float) -> float:
        return value

    return schedule


# ------------------------------------------------------------------------- replay buffers
_BUFFER_ARRAYS = ("observations", "next_observations", "actions", "rewards", "dones", "timeouts")


def save_replay_buffer(buffer: Any, path: str | Path) -> None:
    """An SB3 ``ReplayBuffer``'s arrays and position as an ``.npz``."""
    arrays = {name: getattr(buffer, name) for name in _BUFFER_ARRAYS}
    arrays = {k: v for k, v in arrays.items() if v is not None}
    _write_npz(Path(path), {**arrays, "pos": np.int64(buffer.pos), "full": np.bool_(buffer.full)})


def load_replay_buffer(buffer: Any, path: str | Path) -> None:
    """Fill ``buffer`` (the model's fresh ``ReplayBuffer``) from ``save_replay_buffer``'s file."""
    arrays = _read_npz(Path(path), "replay buffer", ("observations", "actions", "pos", "full"))
    for name in _BUFFER_ARRAYS:
        if name in arrays:
            target = getattr(buffer, name)
            if target is None or target.shape != arrays[name].shape:
                raise ValueError(f"replay buffer file {path}: {name} does not fit this model")
            target[...] = arrays[name]
    buffer.pos, buffer.full = int(arrays["pos"]), bool(arrays["full"])


def convert_pickled_vecnormalize(pickled: str | Path, target: str | Path) -> None:
    """Rewrite an SB3 ``VecNormalize.save`` pickle (runs before this format) as ``target.npz``.

    This *unpickles* ``pickled``, which runs whatever code it holds: only for a file you trust
    as your own code (e.g. one your own older training run wrote). Nothing else here unpickles.
    """
    import pickle

    with open(pickled, "rb") as handle:
        stats = pickle.load(handle)
    save_normalization(stats, Path(target))
