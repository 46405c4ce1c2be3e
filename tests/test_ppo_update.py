"""``train.rl.ppo_update.SplitUpdatePPO``: SB3's PPO numbers bit for bit, the critic beside."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

th = pytest.importorskip("torch")
pytest.importorskip("stable_baselines3")

from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.logger import Logger  # noqa: E402
from stable_baselines3.common.policies import ActorCriticPolicy  # noqa: E402
from stable_baselines3.common.vec_env import DummyVecEnv  # noqa: E402

from forcetrack.train.rl.ppo_update import SplitUpdatePPO, splittable, trainer_class  # noqa: E402


class RandomWalk(gym.Env):
    """Observations and rewards from a seeded generator, the reward penalising the action: a
    deterministic stand-in whose returns depend on what the policy does."""

    observation_space = gym.spaces.Box(-10.0, 10.0, (7,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (3,), np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return self.np_random.normal(size=7).astype(np.float32), {}

    def step(self, action):
        self.t += 1
        obs = self.np_random.normal(size=7).astype(np.float32)
        reward = float(-np.sum((action - 0.3 * obs[:3]) ** 2))
        return obs, reward, False, self.t >= 50, {}


def trained(cls: type, steps: int, **kwargs):
    """A model of ``cls`` after ``steps`` agent steps from the same seeds."""
    kwargs = {"n_steps": 64, "batch_size": 128, "n_epochs": 3, **kwargs}
    n_envs = kwargs.pop("n_envs", 8)
    model = cls(
        kwargs.pop("policy", "MlpPolicy"), DummyVecEnv([RandomWalk] * n_envs), seed=3, device="cpu",
        **{"policy_kwargs": {"net_arch": [16, 16], "log_std_init": -1.0}, **kwargs},
    )  # fmt: skip
    logger = Logger(None, [])  # SB3's default logger would make a folder in /tmp
    logger.records = []  # every update's entries, in order (the logger keeps the last only)
    record = logger.record
    logger.record = lambda key, value, exclude=None: (
        logger.records.append((key, float(value))),
        record(key, value, exclude),
    )
    model.set_logger(logger)
    model.learn(steps)
    return model


def logged(model) -> list:
    """The ``train/…`` entries of every update (``time/…`` are wall-clock figures)."""
    return [(key, value) for key, value in model.logger.records if key.startswith("train/")]


def assert_same_weights(a, b) -> None:
    for (name, x), y in zip(
        a.policy.state_dict().items(), b.policy.state_dict().values(), strict=True
    ):
        assert th.equal(x, y), name


def assert_same_model(a, b) -> None:
    for (name, x), y in zip(
        a.policy.state_dict().items(), b.policy.state_dict().values(), strict=True
    ):
        assert th.equal(x, y), name
    states_a = a.policy.optimizer.state_dict()["state"]
    states_b = b.policy.optimizer.state_dict()["state"]
    assert list(states_a) == list(states_b)  # the same order: a saved checkpoint's bytes
    for index, state in states_a.items():
        for key in state:
            assert th.equal(state[key], states_b[index][key]), (index, key)
    assert logged(a) == logged(b)


@pytest.fixture
def one_torch_thread():
    before = th.get_num_threads()
    th.set_num_threads(1)
    yield
    th.set_num_threads(before)


@pytest.mark.parametrize(
    "kwargs",
    [
        {},  # minibatches of a quarter rollout, three epochs
        {"batch_size": 512, "clip_range_vf": 0.1, "ent_coef": 0.01, "normalize_advantage": False},
        # 2,048-row minibatches: elementwise operations large enough for OpenMP to split them,
        # were the worker thread on more than one torch thread
        {"n_envs": 16, "n_steps": 128, "batch_size": 2048, "n_epochs": 2},
        # a last minibatch of 12 (512 = 5 × 100 + 12), schedules for the rate and the clip range
        {"batch_size": 100, "learning_rate": lambda p: 1e-3 * p, "clip_range": lambda p: 0.1 + p},
    ],
    ids=["quarter-batches", "whole-rollout-clipped-values", "large-batch", "ragged-schedules"],
)
@pytest.mark.filterwarnings("ignore:You have specified a mini-batch size")
def test_the_split_update_trains_sb3s_numbers_bit_for_bit(kwargs, one_torch_thread, monkeypatch):
    passes = []
    critic_pass = SplitUpdatePPO._critic_pass
    monkeypatch.setattr(
        SplitUpdatePPO, "_critic_pass", lambda self, *a: passes.append(1) or critic_pass(self, *a)
    )
    steps = 3 * kwargs.get("n_envs", 8) * kwargs.get("n_steps", 64)
    sb3, split = trained(PPO, steps, **kwargs), trained(SplitUpdatePPO, steps, **kwargs)
    assert splittable(split)
    assert split._n_updates == sb3._n_updates == 3 * kwargs.get("n_epochs", 3)
    rollout = kwargs.get("n_envs", 8) * kwargs.get("n_steps", 64)
    minibatches = -(-rollout // kwargs.get("batch_size", 128))
    assert len(passes) == 3 * kwargs.get("n_epochs", 3) * minibatches  # the split path ran
    assert len(logged(split)) >= 3 * 10  # three updates' entries
    assert_same_model(sb3, split)
    # and the update did something: the weights moved from the shared initialization
    fresh = trained(PPO, 0, **kwargs)
    assert not th.equal(fresh.policy.log_std, split.policy.log_std)


class Doubled(ActorCriticPolicy):
    def evaluate_actions(self, obs, actions):
        values, log_prob, entropy = super().evaluate_actions(obs, actions)
        return 2 * values, log_prob, entropy


@pytest.mark.parametrize(
    "kwargs",
    [
        {"target_kl": 0.001},  # SB3 may stop an epoch early
        {"policy_kwargs": {"net_arch": [16, 16], "activation_fn": th.nn.RReLU}},  # random draws
        {"policy": Doubled},  # its own evaluate_actions, which the split passes would skip
    ],
    ids=["target-kl", "random-activation", "overridden-pass"],
)
def test_what_it_cannot_split_runs_sb3s_own_update(kwargs, one_torch_thread):
    th.manual_seed(0)
    sb3 = trained(PPO, 1024, **kwargs)
    th.manual_seed(0)
    split = trained(SplitUpdatePPO, 1024, **kwargs)
    assert not splittable(split)
    assert_same_model(sb3, split)


def test_more_torch_threads_run_sb3s_own_update():
    before = th.get_num_threads()
    try:
        th.set_num_threads(2)
        model = trained(SplitUpdatePPO, 0)
        assert not splittable(model)
    finally:
        th.set_num_threads(before)


def test_only_ppo_is_trained_by_the_split_class():
    from stable_baselines3 import SAC

    assert trainer_class(PPO) is SplitUpdatePPO
    assert trainer_class(SAC) is SAC


def test_its_saved_models_load_as_plain_ppo(tmp_path, one_torch_thread):
    model = trained(SplitUpdatePPO, 512)
    model.save(tmp_path / "model.zip")
    loaded = PPO.load(tmp_path / "model.zip", device="cpu")
    assert type(loaded) is PPO
    assert_same_weights(model, loaded)


def test_load_model_loads_as_the_trainers_class_and_refuses_another(tmp_path, one_torch_thread):
    from stable_baselines3 import SAC

    from forcetrack.policies.residual.algorithms import algorithm
    from forcetrack.policies.residual.saved import load_model

    model = trained(SplitUpdatePPO, 512)
    model.save(tmp_path / "model.zip")
    loaded = load_model(tmp_path / "model.zip", algorithm("ppo"), model_class=SplitUpdatePPO)
    assert type(loaded) is SplitUpdatePPO
    assert_same_weights(model, loaded)
    with pytest.raises(TypeError, match="SAC is not a PPO"):
        load_model(tmp_path / "model.zip", algorithm("ppo"), model_class=SAC)


def test_another_optimizer_gives_the_same_numbers(one_torch_thread):
    kwargs = {"policy_kwargs": {"net_arch": [16, 16], "optimizer_class": th.optim.SGD}}
    sb3, split = trained(PPO, 1024, **kwargs), trained(SplitUpdatePPO, 1024, **kwargs)
    assert splittable(split)
    assert_same_model(sb3, split)


def test_separate_features_extractors_run_sb3s_own_update(one_torch_thread):
    kwargs = {"policy_kwargs": {"net_arch": [16, 16], "share_features_extractor": False}}
    model = trained(SplitUpdatePPO, 0, **kwargs)
    assert not splittable(model)


@pytest.mark.parametrize("half", ["_actor_pass", "_critic_pass"])
def test_an_error_in_either_half_is_raised_and_ends_the_critics_thread(half, one_torch_thread):
    import threading

    model = trained(SplitUpdatePPO, 512)

    def broken(batch, clip):
        raise FloatingPointError(half)

    setattr(model, half, broken)
    with pytest.raises(FloatingPointError, match=half):
        model.learn(512)
    delattr(model, half)
    assert not any(t.name == "forcetrack-critic" for t in threading.enumerate())
    model.learn(512)  # the next update runs: nothing waits on the failed one's thread


def test_it_trains_from_another_thread(one_torch_thread):
    import threading

    done = []
    worker = threading.Thread(target=lambda: done.append(trained(SplitUpdatePPO, 1024)))
    worker.start()
    worker.join(timeout=120)
    assert done and done[0]._n_updates == 2 * 3


@pytest.mark.skipif(not hasattr(__import__("os"), "fork"), reason="fork")
def test_a_forked_child_trains_with_its_own_critic_thread(one_torch_thread):
    import multiprocessing

    trained(SplitUpdatePPO, 512)  # the parent's critic thread exists now
    context = multiprocessing.get_context("fork")
    with context.Pool(1) as pool:  # the child would wait forever on the parent's thread
        result = pool.apply_async(_train_in_child)
        assert result.get(timeout=120) == _train_in_child()


def _train_in_child() -> float:
    return trained(SplitUpdatePPO, 512).policy.log_std.sum().item()
