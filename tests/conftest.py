"""Helpers shared by the test files (pytest puts this folder on ``sys.path``: ``from conftest
import push_policy``)."""

from __future__ import annotations

from typing import Any

import numpy as np

from forcetrack.envs import unpack_obs
from forcetrack.policies.residual.action import DEFAULT_ACTION


def push_policy(obs: np.ndarray) -> np.ndarray:
    """A crude joint-space PD towards the desired point, on one observation (19,) or a batch
    (n, 19): drives the arm into the wall."""
    o = unpack_obs(obs)
    return np.stack(
        [300.0 * (o.x_des[..., 0] - o.x[..., 0]) - 20.0 * o.dq[..., 0], 80.0 - 20.0 * o.dq[..., 1]],
        axis=-1,
    )


def zero_agent(obs: np.ndarray, deterministic: bool = True) -> np.ndarray:
    """A residual agent that always answers a = 0 (one row)."""
    return np.zeros((1, DEFAULT_ACTION.dim), dtype=np.float32)


def wobbly_agent(obs: np.ndarray, deterministic: bool = True) -> np.ndarray:
    """A deterministic, observation-dependent agent that moves every gain (not a constant)."""
    obs = np.asarray(obs, dtype=np.float64).reshape(-1)
    phase = np.arange(1, DEFAULT_ACTION.dim + 1)
    return (0.6 * np.sin(phase * (obs[:13].sum() + 1.0))).astype(np.float32)[None, :]


def assert_same(native: Any, reference: Any, where: str) -> None:
    """``native`` equals ``reference`` exactly, recursively: tuples, dicts (same keys), object
    arrays element by element, arrays in dtype and every bit (a vector env against
    ``SyncVectorEnv``'s step or reset results)."""
    if isinstance(reference, tuple):
        assert len(native) == len(reference), where
        for k, (a, b) in enumerate(zip(native, reference, strict=True)):
            assert_same(a, b, f"{where}[{k}]")
    elif isinstance(reference, dict):
        assert sorted(native) == sorted(reference), where
        for key in reference:
            assert_same(native[key], reference[key], f"{where}[{key!r}]")
    elif isinstance(reference, np.ndarray) and reference.dtype == object:
        assert native.dtype == object and native.shape == reference.shape, where
        for a, b in zip(native, reference, strict=True):
            assert_same(a, b, where)
    elif isinstance(reference, np.ndarray):
        assert native.dtype == reference.dtype, where
        np.testing.assert_array_equal(native, reference, err_msg=where)
    else:
        assert native == reference, where


def contact_row(
    config: Any, wall: tuple[float, float, float], pid: tuple[float, float]
) -> tuple[Any, np.ndarray]:
    """A controller's configuration record and one fresh state row in contact, inverting ``wall``
    = (K_e, B_e, x_e), with the PID states ``pid`` = (ξ, η) and unit gain factors."""
    from forcetrack.policies.model import FACTOR_FIELDS, allocate_data, build_model
    from forcetrack.policies.modes import CONTACT

    model = build_model(config)
    data = allocate_data(model, 1)
    data.state[0] = model.initial_state[0]
    st = data.state[0]
    for name in FACTOR_FIELDS:
        st[name] = 1.0
    st["mode"] = CONTACT
    st["wall_k"], st["wall_b"], st["wall_x"] = wall
    st["outer"]["pid"]["xi"], st["outer"]["pid"]["eta"] = pid
    return model.config[0], data.state
