"""A saved residual agent's network, evaluated deterministically in float64 (numba, no BLAS).

Why: torch picks its float32 matrix kernels by CPU (AVX2, AVX-512, …), so the same ``model.zip``
scored on two x86-64 machines gave rows up to 25 % apart (``docs/study-v2.md``). Here the
policy's deterministic action is computed from the saved weights with explicit loops in a fixed
summation order, in float64, without fast-math (so no reassociation and no FMA contraction):
every machine computes the same bits, given the same libm ``tanh``/``exp`` the plant already
relies on. torch only trains; validation and test scoring both use this pass.

The pass, per row (SB3's ``predict(deterministic=True)`` for our models):

    z = clip((o − μ)/√(σ² + ε), −c, c)        VecNormalize's observation transform (float64)
    h_l = act(W_l h_{l−1} + b_l)               hidden layers (PPO: tanh; SAC: ReLU)
    a = W_out h + b_out                        the mean action (SAC: tanh(·), its squashing)
    a = clip(a, −1, 1)                          SB3 clips to the Box action space

Each sum is bias + Σ_i W[j, i]·x[i] accumulated in order i = 0, 1, … .

``AgentNetwork`` holds plain arrays (weights, biases, normalization statistics), so it does not
care how they were stored: ``network_from_state_dict`` takes a torch state dict's arrays and
``load_network`` reads ``policy.pth`` from an SB3 ``model.zip`` with
``torch.load(weights_only=True)`` (no pickled code runs).
"""

from __future__ import annotations

import io
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from forcetrack.envs.jit import njit
from forcetrack.policies.residual.algorithms import ALGORITHMS

ACTIVATIONS = {"tanh": 0, "relu": 1}
# The actor's layers in an SB3 state dict, per algorithm: (hidden layer prefix, mean layer
# prefix), and the hidden activation; named once, in the algorithms' table. A recurrent actor
# (an LSTM before its MLP) has no float64 pass here: it runs through torch.
_FEEDFORWARD = {name: entry for name, entry in ALGORITHMS.items() if not entry.recurrent}
ACTOR_LAYERS = {
    name: (f"{entry.hidden_layers}.", f"{entry.mean_layer}.")
    for name, entry in _FEEDFORWARD.items()
}
HIDDEN_ACTIVATION = {name: entry.hidden_activation for name, entry in _FEEDFORWARD.items()}


@dataclass(frozen=True)
class AgentNetwork:
    """The deterministic actor of a trained agent as plain float64 arrays.

    ``weights[l]`` is (out, in) and ``biases[l]`` (out,), hidden layers first, the mean layer
    last; ``activation`` is the hidden layers' (``"tanh"``/``"relu"``); ``squash`` applies tanh
    to the output (SAC). ``obs_mean``, ``obs_var``, ``epsilon``, ``clip_obs`` are VecNormalize's
    observation statistics (``normalize=False``: the network sees raw features).
    """

    weights: tuple[np.ndarray, ...]
    biases: tuple[np.ndarray, ...]
    activation: str
    squash: bool
    obs_mean: np.ndarray
    obs_var: np.ndarray
    epsilon: float = 1e-8
    clip_obs: float = 10.0
    normalize: bool = True

    def __post_init__(self) -> None:
        if self.activation not in ACTIVATIONS:
            raise ValueError(
                f"activation must be one of {sorted(ACTIVATIONS)}, got {self.activation!r}"
            )
        if not self.weights or len(self.weights) != len(self.biases):
            raise ValueError("the network needs as many weight matrices as bias vectors (>= 1)")
        weights = tuple(np.ascontiguousarray(w, dtype=np.float64) for w in self.weights)
        biases = tuple(np.ascontiguousarray(b, dtype=np.float64) for b in self.biases)
        width = weights[0].shape[1]
        for layer, (w, b) in enumerate(zip(weights, biases, strict=True)):
            if w.ndim != 2 or w.shape[1] != width or b.shape != (w.shape[0],):
                raise ValueError(
                    f"layer {layer}: weight {w.shape} and bias {b.shape} do not chain from {width}"
                )
            if not (np.isfinite(w).all() and np.isfinite(b).all()):
                raise ValueError(f"layer {layer} has non-finite weights")
            width = w.shape[0]
        mean = np.ascontiguousarray(self.obs_mean, dtype=np.float64).reshape(-1)
        var = np.ascontiguousarray(self.obs_var, dtype=np.float64).reshape(-1)
        if mean.shape != (self.obs_dim_of(weights),) or var.shape != mean.shape:
            raise ValueError(
                f"observation statistics of shape {mean.shape}/{var.shape} do not fit the "
                f"network's input ({self.obs_dim_of(weights)},)"
            )
        set_ = object.__setattr__
        set_(self, "weights", weights)
        set_(self, "biases", biases)
        set_(self, "obs_mean", mean)
        set_(self, "obs_var", var)
        set_(self, "epsilon", float(self.epsilon))
        set_(self, "clip_obs", float(self.clip_obs))
        # The kernel's argument form: every layer in one flat array, with offsets.
        sizes = [w.shape[0] for w in weights]
        set_(self, "_flat_w", np.concatenate([w.reshape(-1) for w in weights]))
        set_(self, "_flat_b", np.concatenate(biases))
        set_(self, "_sizes", np.array([weights[0].shape[1], *sizes], dtype=np.int64))
        set_(self, "_scale", 1.0 / np.sqrt(var + self.epsilon))

    @staticmethod
    def obs_dim_of(weights: tuple[np.ndarray, ...]) -> int:
        return int(weights[0].shape[1])

    @property
    def obs_dim(self) -> int:
        return self.obs_dim_of(self.weights)

    @property
    def action_dim(self) -> int:
        return int(self.weights[-1].shape[0])

    def __call__(self, features: np.ndarray) -> np.ndarray:
        """Actions (n, k) float64 for raw features (n, obs_dim) or (obs_dim,) → (k,)."""
        x = np.asarray(features)
        single = x.ndim == 1
        x = np.ascontiguousarray(x.reshape(1, -1) if single else x, dtype=np.float64)
        if x.ndim != 2 or x.shape[1] != self.obs_dim:
            raise ValueError(f"features must have shape (n, {self.obs_dim}), got {x.shape}")
        out = np.empty((x.shape[0], self.action_dim))
        forward_rows(
            x, self.obs_mean, self._scale, self.clip_obs if self.normalize else -1.0,
            self._flat_w, self._flat_b, self._sizes, ACTIVATIONS[self.activation], self.squash,
            out,
        )  # fmt: skip
        return out[0] if single else out


@njit(cache=True)
def _layer(x: np.ndarray, w: np.ndarray, b: np.ndarray, n_in: int, n_out: int, out: np.ndarray):
    """out[j] = b[j] + Σ_i w[j·n_in + i]·x[i], summed in the order i = 0, 1, … (no BLAS)."""
    for j in range(n_out):
        acc = b[j]
        base = j * n_in
        for i in range(n_in):
            acc += w[base + i] * x[i]
        out[j] = acc


@njit(cache=True)
def forward_rows(
    x: np.ndarray, mean: np.ndarray, scale: np.ndarray, clip: float, w: np.ndarray,
    b: np.ndarray, sizes: np.ndarray, activation: int, squash: bool, out: np.ndarray,
) -> None:  # fmt: skip
    """The actor's deterministic action for every row of ``x`` (see the module docstring).

    ``clip`` < 0 disables the normalization; ``activation`` 0 = tanh, 1 = ReLU. Serial over rows:
    each row's bits do not depend on the batch.
    """
    n_layers = sizes.shape[0] - 1
    width = 0
    for k in range(sizes.shape[0]):
        width = max(width, sizes[k])
    h = np.empty(width)
    g = np.empty(width)
    for r in range(x.shape[0]):
        d = sizes[0]
        for i in range(d):
            v = x[r, i]
            if clip >= 0.0:
                v = min(max((v - mean[i]) * scale[i], -clip), clip)
            h[i] = v
        w_at = 0
        b_at = 0
        for layer in range(n_layers):
            n_in, n_out = sizes[layer], sizes[layer + 1]
            _layer(h, w[w_at:], b[b_at:], n_in, n_out, g)
            w_at += n_in * n_out
            b_at += n_out
            last = layer == n_layers - 1
            for j in range(n_out):
                v = g[j]
                if not last:
                    v = np.tanh(v) if activation == 0 else max(v, 0.0)
                elif squash:
                    v = np.tanh(v)
                h[j] = v
        for j in range(sizes[n_layers]):
            out[r, j] = min(max(h[j], -1.0), 1.0)


def network_from_state_dict(
    state: dict[str, Any],
    algo: str,
    obs_mean: np.ndarray | None = None,
    obs_var: np.ndarray | None = None,
    epsilon: float = 1e-8,
    clip_obs: float = 10.0,
    normalize: bool = True,
) -> AgentNetwork:
    """The actor of an SB3 PPO/SAC state dict (arrays or tensors) with its statistics.

    Without statistics (``obs_mean`` None) the network runs on raw features.
    """
    if algo not in ACTOR_LAYERS:
        raise ValueError(f"algo must be one of {sorted(ACTOR_LAYERS)}, got {algo!r}")
    hidden, mean_layer = ACTOR_LAYERS[algo]
    arrays = {k: np.asarray(_as_array(v), dtype=np.float64) for k, v in state.items()}
    indices = sorted({int(k[len(hidden) :].split(".")[0]) for k in arrays if k.startswith(hidden)})
    try:
        weights = [arrays[f"{hidden}{i}.weight"] for i in indices] + [arrays[f"{mean_layer}weight"]]
        biases = [arrays[f"{hidden}{i}.bias"] for i in indices] + [arrays[f"{mean_layer}bias"]]
    except KeyError as error:
        raise ValueError(
            f"the {algo} state dict has no {error.args[0]}: not an SB3 {algo} actor"
        ) from None
    dim = weights[0].shape[1]
    if obs_mean is None:
        normalize = False
        obs_mean, obs_var = np.zeros(dim), np.ones(dim)
    return AgentNetwork(
        tuple(weights), tuple(biases), HIDDEN_ACTIVATION[algo], algo == "sac",
        np.asarray(obs_mean), np.asarray(obs_var), epsilon, clip_obs, normalize,
    )  # fmt: skip


def _as_array(value: Any) -> np.ndarray:
    detach = getattr(value, "detach", None)
    return detach().cpu().numpy() if detach is not None else np.asarray(value)


def read_state_dict(model_path: str | Path) -> dict[str, np.ndarray]:
    """``policy.pth`` of an SB3 ``model.zip`` as arrays (``torch.load(weights_only=True)``)."""
    import torch

    path = Path(model_path)
    try:
        with zipfile.ZipFile(path) as archive:
            raw = archive.read("policy.pth")
    except FileNotFoundError:
        raise ValueError(f"model file {path} does not exist") from None
    except (zipfile.BadZipFile, KeyError, OSError) as error:
        raise ValueError(f"could not load an SB3 model from {path}: {error!r}") from None
    try:
        state = torch.load(io.BytesIO(raw), map_location="cpu", weights_only=True)
    except Exception as error:  # an unpickling error of weights_only's restricted loader
        raise ValueError(
            f"could not load an SB3 model from {path}: policy.pth is not a plain state dict "
            f"({error!r})"
        ) from None
    return {k: _as_array(v) for k, v in state.items()}


def load_network(model_path: str | Path, algo: str, normalizer: Any | None = None) -> AgentNetwork:
    """The float64 actor of ``model_path`` with ``normalizer``'s statistics (an object with
    ``mean``, ``var``, ``epsilon``, ``clip`` and ``enabled``, e.g. ``policies.residual.agent``'s
    VecNormalize reader), or on raw features if ``normalizer`` is None."""
    state = read_state_dict(model_path)
    if normalizer is None or not getattr(normalizer, "enabled", True):
        return network_from_state_dict(state, algo)
    return network_from_state_dict(
        state, algo, normalizer.mean, normalizer.var, normalizer.epsilon, normalizer.clip
    )
