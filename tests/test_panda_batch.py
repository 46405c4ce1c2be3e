"""The Panda's evaluation as vector batches (``train.panda_rollout.rollout_panda_batch``): each
row is ``rollout_panda``'s episode bit for bit, and ``evaluate``'s vector backend gives the
processes backend's records. Short episodes (1.2 s: approach and first contact), a few rows."""

from __future__ import annotations

import importlib.util
import math

import numpy as np
import pytest

from forcetrack.envs.config import RandomizationConfig

HAVE_PANDA = all(importlib.util.find_spec(p) for p in ("mujoco", "gymnasium_robotics"))
pytestmark = pytest.mark.skipif(not HAVE_PANDA, reason="needs the panda extra")

BATCHED = ("annpftic", "aftic", "annpftic-robust", "annpftic-robust-dynamic")
STEPS = 1200  # 1.2 s: the hold, the descent and (on the raised tables) contact
RAISED = 0.345  # m: 5 mm below the tool's start (4.5 cm above the assumed table), met at ~0.85 s
# The arm starts moving at 0.5 s; a joint speed limit of 0.01 rad/s ends the episode soon after.
FAILING = {"max_joint_speed": 0.01}


def _randomization():
    from forcetrack.envs.panda.plant import PandaRandomization

    surface = RandomizationConfig(wall_stiffness=(1000.0, 8000.0), wall_position=(0.33, 0.35))
    return PandaRandomization(surface=surface, payload_mass=(0.0, 1.0), link_mass_scale=(0.8, 1.2))


def _scenarios():
    from forcetrack.train.scenarios import Scenario

    short = {"max_episode_steps": STEPS}
    return [
        Scenario("contact_case2", dict(short), {"case": 2, "wall_position": RAISED}),
        Scenario("stiff", dict(short), {"wall_stiffness": 30_000.0, "wall_position": RAISED}),
        Scenario("fails", {**short, **FAILING}, {}),
        # noise, every plant parameter drawn per seed, one of them overridden by the options
        Scenario(
            "noisy_random",
            {**short, "randomization": _randomization()},
            {"force_noise_std": 0.5, "payload_mass": 0.5},
        ),
    ]


def _runs():
    return [(s.env_kwargs, s.options, 1000 + k) for s in _scenarios() for k in range(2)]


def _same(a: object, b: object) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a):
        return math.isnan(b)
    if isinstance(a, np.ndarray):
        return a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b, equal_nan=True)
    if isinstance(a, list | tuple):
        return type(a) is type(b) and len(a) == len(b) and all(map(_same, a, b))
    return type(a) is type(b) and a == b


@pytest.mark.parametrize("name", BATCHED)
def test_batch_rows_are_single_rollouts_bit_for_bit(name: str) -> None:
    from forcetrack.train.panda_rollout import rollout_panda, rollout_panda_batch
    from forcetrack.train.registry import PANDA, build_policy

    runs = _runs()
    batch = rollout_panda_batch(build_policy(name, PANDA), runs)
    for (kwargs, options, seed), row in zip(runs, batch, strict=True):
        single = rollout_panda(build_policy(name, PANDA), kwargs, seed, options).to_dict()
        for field, value in single.items():
            assert _same(value, row.to_dict()[field]), (name, options, seed, field)
    lengths = [len(t.t) for t in batch]
    failed = [t.terminated for t in batch]
    # The failing rows end early (joint speed), the others run their STEPS.
    assert failed == [False] * 4 + [True] * 2 + [False] * 2
    assert all(100 < n < 900 for n, f in zip(lengths, failed, strict=True) if f)
    assert {t.termination_reason for t in batch if t.terminated} == {"joint_speed_limit"}
    assert all(n == STEPS for n, f in zip(lengths, failed, strict=True) if not f)
    # contact was made on the raised tables (the force path is exercised), and the noisy rows
    # measure a force that differs from the true one
    assert all(np.nanmax(t.force) > 1.0 for t in batch[:4])
    assert all(np.any(t.force_measured != t.force) for t in batch[6:])


@pytest.mark.slow
def test_vector_backend_gives_the_processes_backends_records() -> None:
    """``evaluate`` on the Panda: the batched names through the vector env, the bound one
    episode at a time in both backends; every record's metrics equal."""
    from forcetrack.train.evaluate import evaluate
    from forcetrack.train.panda_rollout import PANDA_ENV
    from forcetrack.train.registry import PANDA_ORACLE

    policies = [*BATCHED, PANDA_ORACLE]
    suite = _scenarios()
    kwargs = {"seeds": 2, "workers": 1, "progress": False, "env_id": PANDA_ENV}
    vector = evaluate(policies, suite, backend="auto", **kwargs)
    processes = evaluate(policies, suite, backend="processes", **kwargs)
    assert len(vector) == len(processes) == len(policies) * len(suite) * 2
    for mine, theirs in zip(vector, processes, strict=True):
        assert mine.keys() == theirs.keys()
        for key, value in theirs.items():
            assert _same(mine[key], value), (mine["policy"], mine["scenario"], key)
    assert sum(r["policy"] == PANDA_ORACLE for r in vector) == len(suite) * 2


def test_one_batch_shares_one_time_limit() -> None:
    from forcetrack.train.panda_rollout import vector_keywords

    runs = [({"max_episode_steps": 10}, {}, 0), ({"max_episode_steps": 20}, {}, 1)]
    with pytest.raises(ValueError, match="max_episode_steps"):
        vector_keywords(runs)
    keywords = vector_keywords([({"max_joint_speed": 0.5}, {}, 0), ({}, {}, 1)])
    assert keywords == {"max_joint_speed": [0.5, 20.0]}


def test_the_oracle_runs_one_episode_at_a_time_and_bad_names_fail_as_before() -> None:
    from forcetrack.train.evaluate import evaluate, one_at_a_time
    from forcetrack.train.panda_rollout import PANDA_ENV
    from forcetrack.train.registry import PANDA_ORACLE

    assert one_at_a_time(PANDA_ORACLE, PANDA_ENV)
    assert not any(one_at_a_time(name, PANDA_ENV) for name in BATCHED)
    assert not one_at_a_time("annpftic", "forcetrack/TwoLinkWall-v0")
    for backend in ("auto", "vector", "processes"):
        with pytest.raises(ValueError, match=r"annpftic-ee.*no Panda version") as error:
            evaluate(["annpftic-ee"], _scenarios(), 1, backend=backend, env_id=PANDA_ENV)
        assert "\n" not in str(error.value)


class _PrivilegedAnnpftic:
    """A privileged policy that predicts on batches: ANNPFTIC on the first 39 entries of the
    privileged observation, noting the widths it was given."""

    privileged = True

    def __init__(self) -> None:
        from forcetrack.train.registry import PANDA, build_policy

        self.inner, self.widths = build_policy("annpftic", PANDA), set()

    def reset(self, n_envs: int | None = None) -> None:
        self.inner.reset(n_envs)

    def predict(self, obs: np.ndarray, **kwargs: object) -> tuple[np.ndarray, None]:
        self.widths.add(obs.shape[-1])
        return self.inner.predict(np.ascontiguousarray(obs[..., :39]), **kwargs)


def test_a_privileged_batch_sees_the_privileged_observation() -> None:
    """A privileged policy's batch runs on ``PrivilegedPandaWallVector`` (51 entries a row) and
    each row is its ``rollout_panda`` (on ``PrivilegedPandaWall``) bit for bit."""
    from forcetrack.train.panda_rollout import rollout_panda, rollout_panda_batch

    runs = _runs()[2:4]  # the stiff table, two seeds
    policy = _PrivilegedAnnpftic()
    batch = rollout_panda_batch(policy, runs)
    assert policy.widths == {51}
    for (kwargs, options, seed), row in zip(runs, batch, strict=True):
        single = rollout_panda(_PrivilegedAnnpftic(), kwargs, seed, options).to_dict()
        assert all(_same(value, row.to_dict()[k]) for k, value in single.items())
