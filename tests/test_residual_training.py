"""``train.rl``: residual training end to end, its options, run folders and model files."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from forcetrack.policies.residual.action import (
    DEFAULT_ACTION,
)
from forcetrack.policies.residual.agent import ResidualANNPFTICPolicy

ENV_ID = "forcetrack.policies.residual:forcetrack/TwoLinkWallResidual-v0"
RANDOM_WALL_SEED = 7  # a randomized wall far from the nominal one (checked below)


# ---------------------------------------------------------------------------- smoke training
@pytest.mark.slow
@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_smoke_training_saves_loads_and_predicts(tmp_path, algo, monkeypatch):
    import tempfile

    from forcetrack.train.rl import train_residual

    temp = tmp_path / "temp"  # the user's temporary folder: no run leaves a folder there
    temp.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(temp))
    if algo == "ppo":  # built and resumed as the split update's class (train.rl.ppo_update)
        from forcetrack.train.rl.ppo_update import SplitUpdatePPO

        updates = []
        split_train = SplitUpdatePPO.train
        monkeypatch.setattr(SplitUpdatePPO, "train", lambda m: updates.append(1) or split_train(m))

    out = tmp_path / algo
    hp = ["--hp", "n_steps=32", "--hp", "batch_size=64"] if algo == "ppo" else [
        "--hp", "learning_starts=64", "--hp", "batch_size=32", "--hp", "buffer_size=1000"
    ]  # fmt: skip
    # PPO on the native vector env (the default), SAC on SB3's DummyVecEnv.
    vec_env = ["--vec-env", "native", "--hp", "n_envs=4"] if algo == "ppo" else []
    common = [
        "--algo", algo, "--out", str(out), "--no-progress-bar", "--eval-freq", "128",
        "--checkpoint-freq", "128", *vec_env, *hp,
    ]  # fmt: skip
    assert train_residual.main(["--timesteps", "128", *common]) == 0
    files = ("model.zip", "vecnormalize.npz", "residual_config.json", "command.txt")
    assert all((out / name).is_file() for name in (*files, "training_curve.png"))
    assert "--timesteps 128" in (out / "command.txt").read_text()
    assert "# torch cpu capability " in (out / "command.txt").read_text()
    checkpoint = next((out / "checkpoints").glob(f"{algo}_*_steps.zip"))
    before = (out / "config.json").read_text()
    # Another run into the same folder is refused (nothing written); resuming it is not.
    assert train_residual.main(["--timesteps", "128", "--seed", "3", *common]) == 2
    assert (out / "config.json").read_text() == before
    if algo == "ppo":
        first_run = len(updates)
    assert train_residual.main(["--timesteps", "192", "--resume", str(checkpoint), *common]) == 0
    # SB3's own logger made an empty SB3-<time> folder per run; torch's one torchinductor_<user>
    # cache folder (made when any torch optimizer is built) is torch's, shared by every run
    assert [p.name for p in temp.iterdir() if p.name.startswith("SB3-")] == []
    if algo == "ppo":
        assert first_run >= 1 and len(updates) > first_run

    policy = ResidualANNPFTICPolicy(out / "model.zip")
    env = gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0", wall_stiffness=3000.0)
    obs, _ = env.reset(seed=0)
    policy.reset()
    for _ in range(3600):  # into the contact phase, where the agent acts
        torque, state = policy.predict(obs)
        assert state is None and torque.shape == (2,) and np.all(np.isfinite(torque))
        obs, _, terminated, _, _ = env.step(torque)
        assert not terminated
    assert policy.trace().mode[0] == 1.0
    low, high = DEFAULT_ACTION.factor_bounds()
    factors = policy.gain_factors
    assert np.all(factors >= low) and np.all(factors <= high)  # inside the checked box

    if algo == "ppo":  # forcetrack evaluate with a batched classical policy and the model
        from forcetrack.train.evaluate import evaluate
        from forcetrack.train.scenarios import get_suite

        runs = evaluate(
            ["annpftic-tuned", str(out / "model.zip")], get_suite("tiny"), seeds=1, workers=2,
            progress=False,
        )  # fmt: skip
        assert len(runs) == 4
        by = {(r["policy"], r["scenario"]): r["rms_force_error_N"] for r in runs}
        for scenario in {r["scenario"] for r in runs}:
            # A barely trained agent (actor mean started at exactly 0) is still ≈ its base,
            # annpftic-tuned (``--base tuned``, the default).
            plain, agent = by[("annpftic-tuned", scenario)], by[(str(out / "model.zip"), scenario)]
            assert abs(agent - plain) <= 0.25 * plain + 0.01, (scenario, agent, plain)


def test_the_initial_actor_is_exactly_annpftic():
    from stable_baselines3.common.vec_env import DummyVecEnv

    from forcetrack.train.rl.config import ALGORITHMS, RunConfig, algo_config
    from forcetrack.train.rl.model import build_model

    run = RunConfig()
    for algo in ALGORITHMS:
        run.algo = algo
        hp = algo_config(algo, {"buffer_size": 100} if algo == "sac" else {})
        venv = DummyVecEnv([lambda: gym.make(ENV_ID)])
        model = build_model(run, hp, venv)
        obs = np.random.default_rng(0).normal(size=(8, 18)).astype(np.float32)
        action, _ = model.predict(obs, deterministic=True)
        assert np.array_equal(action, np.zeros((8, 5), np.float32)), algo


# ------------------------------------------------------------------- bad options lose nothing
@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--hp", "learning_rate=abc"], "learning_rate must be a finite number"),
        (["--hp", "n_envs=0"], "n_envs must be in [1, inf)"),
        (["--hp", "net_arch=5"], "net_arch must be a tuple of positive ints"),
        (["--torch-threads", "0"], "torch_threads must be a positive integer"),
        (["--timesteps", "0"], "timesteps must be a positive integer"),
        (["--out", ""], "out must be a folder path"),
    ],
)
def test_bad_training_options_are_usage_errors_and_touch_nothing(tmp_path, capsys, argv, message):
    from forcetrack.train.rl import train_residual

    out = tmp_path / "run"
    out.mkdir()
    (out / "config.json").write_text("old")
    code = train_residual.main(["--out", str(out), "--overwrite", *argv])
    assert code == 2
    assert message in capsys.readouterr().err
    assert (out / "config.json").read_text() == "old"
    assert sorted(p.name for p in out.iterdir()) == ["config.json"]


def test_resume_refuses_another_schedule_or_an_older_target(tmp_path, capsys):
    import json
    from dataclasses import asdict

    from forcetrack.train.rl import train_residual
    from forcetrack.train.rl.config import RunConfig, algo_config
    from forcetrack.train.rl.run_folder import schedule_record

    out = tmp_path / "run"
    (out / "checkpoints").mkdir(parents=True)
    checkpoint = out / "checkpoints" / "ppo_4096_steps.zip"
    checkpoint.write_bytes(b"zip")
    (out / "checkpoints" / "ppo_vecnormalize_4096_steps.npz").write_bytes(b"npz")
    saved = schedule_record(RunConfig())
    (out / "residual_config.json").write_text(json.dumps(saved))
    # The run's options, which a resume is checked against (a folder without them is refused).
    record = {
        "run": asdict(RunConfig(out=str(out))),
        "hyperparameters": asdict(algo_config("ppo", {})),
    }
    (out / "config.json").write_text(json.dumps(record, default=str))
    common = ["--out", str(out), "--resume", str(checkpoint)]
    assert train_residual.main([*common, "--agent-period", "10", "--timesteps", "9000"]) == 2
    assert "agent_period=20" in capsys.readouterr().err
    assert train_residual.main([*common, "--algo", "sac", "--timesteps", "9000"]) == 2
    assert "algo='ppo'" in capsys.readouterr().err
    assert train_residual.main([*common, "--timesteps", "4096"]) == 2
    assert "not beyond the checkpoint's 4096 steps" in capsys.readouterr().err


# ------------------------------------------------------------------- residual model files
@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    """A tiny trained run folder (model.zip, vecnormalize.npz, residual_config.json)."""
    from forcetrack.train.rl import train_residual

    out = tmp_path_factory.mktemp("tiny") / "run"
    argv = [
        "--out", str(out), "--timesteps", "256", "--no-progress-bar", "--eval-freq", "100000",
        "--checkpoint-freq", "100000", "--hp", "n_envs=2", "--hp", "n_steps=64",
        "--hp", "batch_size=64", "--hp", "n_epochs=1",
    ]  # fmt: skip
    assert train_residual.main(argv) == 0
    return out


def _copy_run(tiny_run, tmp_path, drop=()):
    import shutil

    target = tmp_path / "copy"
    shutil.copytree(tiny_run, target, ignore=shutil.ignore_patterns("checkpoints", "monitor"))
    for name in drop:
        (target / name).unlink()
    return target


def test_a_run_folder_loads_and_its_missing_files_are_errors(tiny_run, tmp_path):
    ResidualANNPFTICPolicy(tiny_run / "model.zip")  # complete: loads
    no_stats = _copy_run(tiny_run, tmp_path, drop=["vecnormalize.npz"])
    with pytest.raises(ValueError, match=r"vecnormalize\.npz does not exist"):
        ResidualANNPFTICPolicy(no_stats / "model.zip")
    ResidualANNPFTICPolicy(no_stats / "model.zip", unnormalized=True)  # the explicit opt-out
    with pytest.raises(ValueError, match=r"typo\.npz does not exist"):
        ResidualANNPFTICPolicy(tiny_run / "model.zip", vecnormalize_path=tmp_path / "typo.npz")
    (no_stats / "vecnormalize.npz").write_bytes(b"PK\x03\x04 not an npz")
    with pytest.raises(ValueError, match=r"not a readable \.npz"):
        ResidualANNPFTICPolicy(no_stats / "model.zip")


def test_a_missing_or_bad_schedule_file_is_an_error(tiny_run, tmp_path):
    run = _copy_run(tiny_run, tmp_path, drop=["residual_config.json"])
    with pytest.raises(ValueError, match=r"residual_config\.json does not exist"):
        ResidualANNPFTICPolicy(run / "model.zip")
    # The schedule given in full needs no file.
    ResidualANNPFTICPolicy(
        run / "model.zip", agent_period=20, scope="contact", action_config=DEFAULT_ACTION
    )
    (run / "residual_config.json").write_text("{not json")
    with pytest.raises(ValueError, match=r"residual_config\.json is not readable JSON"):
        ResidualANNPFTICPolicy(run / "model.zip")


def test_truncated_mismatched_or_foreign_model_files_fail_at_load(tiny_run, tmp_path):
    import json

    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    run = _copy_run(tiny_run, tmp_path)
    data = (run / "model.zip").read_bytes()
    (run / "model.zip").write_bytes(data[: len(data) // 2])
    with pytest.raises(ValueError, match="could not load an SB3 model"):
        ResidualANNPFTICPolicy(run / "model.zip")
    (run / "model.zip").write_bytes(data)
    config = json.loads((run / "residual_config.json").read_text())
    config["action"]["force_offset_limit"] = 5.0  # a 6-entry action: not this model's
    (run / "residual_config.json").write_text(json.dumps(config))
    with pytest.raises(ValueError, match=r"observation_fields is not the layout"):
        ResidualANNPFTICPolicy(run / "model.zip")  # the record contradicts itself
    config["observation_fields"].append("prev_action_5")  # consistent, but not the model's
    (run / "residual_config.json").write_text(json.dumps(config))
    with pytest.raises(ValueError, match=r"needs \(19,\) to \(6,\)"):
        ResidualANNPFTICPolicy(run / "model.zip")
    (run / "residual_config.json").write_text((tiny_run / "residual_config.json").read_text())
    from forcetrack.policies.residual.saved import save_normalization

    foreign = VecNormalize(
        DummyVecEnv([lambda: gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0")])
    )
    save_normalization(foreign, run / "vecnormalize.npz")
    with pytest.raises(ValueError, match="another env"):
        ResidualANNPFTICPolicy(run / "model.zip")


def test_ctrl_c_saves_a_checkpoint_and_says_how_to_resume(tmp_path, monkeypatch, capsys):
    from stable_baselines3.common.callbacks import BaseCallback

    from forcetrack.train.rl import train_residual
    from forcetrack.train.rl.run_folder import checkpoint_steps

    class Interrupt(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps >= 128:
                raise KeyboardInterrupt
            return True

    original = train_residual._make_callbacks
    monkeypatch.setattr(
        train_residual, "_make_callbacks", lambda *a, **k: [*original(*a, **k), Interrupt()]
    )
    out = tmp_path / "run"
    common = [
        "--out", str(out), "--no-progress-bar", "--eval-freq", "100000",
        "--checkpoint-freq", "100000", "--hp", "n_envs=2", "--hp", "n_steps=64",
        "--hp", "batch_size=64", "--hp", "n_epochs=1",
    ]  # fmt: skip
    assert train_residual.main(["--timesteps", "100000", *common]) == 130  # no traceback
    saved = sorted((out / "checkpoints").glob("ppo_*_steps.zip"))
    assert len(saved) == 1
    steps = checkpoint_steps(saved[0])
    assert steps is not None and steps >= 128
    assert (out / "checkpoints" / f"ppo_vecnormalize_{steps}_steps.npz").is_file()
    assert f"--resume {saved[0]}" in capsys.readouterr().out
    monkeypatch.setattr(train_residual, "_make_callbacks", original)
    resume = ["--timesteps", str(steps + 128), "--resume", str(saved[0])]
    assert train_residual.main([*resume, *common]) == 0
    assert (out / "model.zip").is_file()


def test_failure_rate_logger_counts_finished_episodes_by_reason():
    from forcetrack.train.rl.callbacks import FailureRateLogger

    class Recorder:  # SB3's logger, as far as the callback uses it
        def __init__(self) -> None:
            self.values: dict[str, float] = {}

        def record(self, key: str, value: float) -> None:
            self.values[key] = value

    class Model:
        logger = Recorder()

    callback = FailureRateLogger()
    callback.model = Model()  # BaseCallback.logger is the model's logger
    infos = [{"failure_reason": "force_limit"}, {"failure_reason": None}, {}, {}]
    callback.locals = {"dones": np.array([True, True, False, True]), "infos": infos}
    callback._on_step()
    callback._on_rollout_end()
    assert Model.logger.values == {
        "rollout/failure_rate": 1 / 3,
        "rollout/failures_force_limit": 1 / 3,
    }
