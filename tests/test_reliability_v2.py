"""Reliability v2, one section per class: A data loss and silently wrong results, B untrusted
files run no code (C and D: test_reliability_v2_errors.py). Each test is a reproducer of the
issue (it failed before the fix)."""

from __future__ import annotations

import base64
import fcntl
import json
import os
import pickle
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from forcetrack.policies.residual.agent import ResidualANNPFTICPolicy

ROOT = Path(__file__).resolve().parents[1]
TINY = [
    "--no-progress-bar", "--eval-freq", "128", "--checkpoint-freq", "128", "--hp", "n_envs=2",
    "--hp", "n_steps=64", "--hp", "batch_size=64", "--hp", "n_epochs=1",
]  # fmt: skip


def _train(argv: list[str]) -> int:
    from forcetrack.train.rl import train_residual

    return train_residual.main(argv)


@pytest.fixture(scope="module")
def run0(tmp_path_factory) -> Path:
    """A finished tiny run with checkpoints and a best model."""
    out = tmp_path_factory.mktemp("rel") / "r0"
    assert _train(["--out", str(out), "--timesteps", "256", *TINY]) == 0
    return out


def _copy(run: Path, target: Path) -> Path:
    shutil.copytree(run, target)
    return target


def _visible(folder: Path) -> list[str]:
    return sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file())


# ======================================================================== A. data loss
def test_a1_overwrite_leaves_only_the_new_runs_files(run0, tmp_path):
    from forcetrack.policies.residual.saved import model_data

    run1 = _copy(run0, tmp_path / "r1")
    assert (run1 / "checkpoints" / "ppo_256_steps.zip").is_file()  # the previous run's, listed
    (run1 / "checkpoints" / "ppo_99999_steps.zip").write_bytes(b"a file no run listed")
    argv = [
        "--out",
        str(run1),
        "--overwrite",
        "--timesteps",
        "128",
        *TINY,
        "--hp",
        "net_arch=(16,)",
    ]
    # A file no run listed in the run's folders: refused before anything is removed (a
    # checkpoint of its name would replace it); once the user moves it, --overwrite runs.
    assert _train(argv) == 2
    assert (run1 / "checkpoints" / "ppo_99999_steps.zip").exists()  # not the run's: it stays
    assert (run1 / "checkpoints" / "ppo_256_steps.zip").is_file()  # nothing was removed
    (run1 / "checkpoints" / "ppo_99999_steps.zip").rename(tmp_path / "moved.zip")
    assert _train(argv) == 0
    steps = {p.name for p in (run1 / "checkpoints").iterdir()}
    assert steps == {"ppo_128_steps.zip", "ppo_vecnormalize_128_steps.npz"}
    # The release is this run's model (net_arch [16]), never the previous run's best.
    for name in ("model.zip", "best/best_model.zip", "final_model.zip"):
        if (run1 / name).is_file():
            assert model_data(run1 / name)["policy_kwargs"]["net_arch"] == [16], name
    config = json.loads((run1 / "config.json").read_text())
    assert config["hyperparameters"]["net_arch"] == [16]


def test_a2_a_restore_with_other_options_is_refused(tmp_path, monkeypatch):
    pytest.importorskip("ray")
    from ray import tune

    from forcetrack.train.study import sweep

    path = tmp_path / "exp1"
    built = []
    sweep._tuner(None, path, lambda: built.append(1), {"seeds": [0], "base": "tuned"})
    assert built == [1]
    monkeypatch.setattr(tune.Tuner, "can_restore", staticmethod(lambda _path: True))
    with pytest.raises(ValueError, match=r"--base: .*'tuned'.*'plain'"):
        sweep._tuner(None, path, lambda: None, {"seeds": [0], "base": "plain"})
    with pytest.raises(ValueError, match=r"--seeds"):
        sweep._tuner(None, path, lambda: None, {"seeds": [1], "base": "tuned"})


def test_a2_results_are_never_replaced_by_fewer(tmp_path):
    from forcetrack.train.study.sweep import gather_seeds

    runs = tmp_path / "runs"
    for seed in (0, 1):
        folder = runs / f"seed_{seed}"
        folder.mkdir(parents=True)
        (folder / "validation.json").write_text('{"failures": 0}')
        (folder / "train_summary.json").write_text('{"timesteps": 1}')
    out = tmp_path / "study"
    gather_seeds(runs, out, [0, 1], 2)
    before = (out / "seeds.json").read_text()
    with pytest.raises(ValueError, match=r"holds seeds \['0'\]"):
        gather_seeds(runs, out, [1], 1)
    assert (out / "seeds.json").read_text() == before
    shutil.rmtree(runs / "seed_1")
    with pytest.raises(RuntimeError, match=r"seeds \[1\] have no validation"):
        gather_seeds(runs, out, [0, 1], 1)
    assert (out / "seeds.json").read_text() == before


@pytest.mark.parametrize(
    ("options", "message"),
    [
        (["seeds", "--hp", "foo=1"], "unknown ppo hyperparameter"),
        (["seeds", "--eval-freq", "0"], "--eval-freq must be a positive integer"),
        (["seeds", "--seeds", "-1"], "--seeds must be non-negative"),
        (["seeds", "--seeds", "2", "2"], r"--seeds: \[2\] given more than once"),
        (["seeds", "--hp", "gae_lambda=5"], r"gae_lambda must be in \[0, 1\]"),
        (["baseline", "--out", "."], "is a folder, not a file"),
        (["seeds", "--storage", "FILE"], "--storage: .* is not a folder"),
    ],
)
def test_a3_sweep_options_are_checked_before_ray_starts(
    options, message, monkeypatch, capsys, tmp_path
):
    from forcetrack.train.study import sweep

    (tmp_path / "file").write_text("")
    options = [str(tmp_path / "file") if o == "FILE" else o for o in options]

    def no_ray(*args, **kwargs):
        raise AssertionError("Ray started before the options were checked")

    monkeypatch.setattr(sweep, "init_ray", no_ray)
    with pytest.raises(SystemExit) as exit_info:
        sweep.main(options)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and "error: " in err.strip().splitlines()[-1]  # usage, error
    assert __import__("re").search(message, err.strip().splitlines()[-1]), err


def test_a3_a_failed_or_missing_trial_gathers_nothing():
    from types import SimpleNamespace

    from forcetrack.train.study.sweep import SweepIncompleteError, _check_complete

    ok = SimpleNamespace(error=None, metrics={"x": 1}, config={"seed": 0})
    failed = SimpleNamespace(
        error=RuntimeError("boom\nValueError: bad"), metrics={}, config={"seed": 1}
    )
    with pytest.raises(SweepIncompleteError, match="1 of 2 seeds finished; trial 1: ValueError"):
        _check_complete([ok, failed], 2, "seeds")
    with pytest.raises(SweepIncompleteError, match="1 of 40 trials"):
        _check_complete([ok], 40, "trials")  # an interrupted search
    _check_complete([ok], 1, "seeds")


def test_a4_a_truncated_checkpoint_is_skipped_and_reported(run0, tmp_path, capsys):
    from forcetrack.train.rl.run_folder import latest_checkpoint
    from forcetrack.train.study.sweep import _latest_checkpoint

    run = _copy(run0, tmp_path / "r")
    newest = run / "checkpoints" / "ppo_256_steps.zip"
    data = newest.read_bytes()
    newest.write_bytes(data[: len(data) // 2])  # SIGKILL during a (pre-fix, non-atomic) save
    path, skipped = latest_checkpoint(run)
    assert path == run / "checkpoints" / "ppo_128_steps.zip" and len(skipped) == 1
    assert _latest_checkpoint(run) == path
    assert "skipping a checkpoint that does not load" in capsys.readouterr().out
    # Resuming from it explicitly is a one-line error, not a traceback.
    argv = ["--out", str(run), "--resume", str(newest), "--timesteps", "384", *TINY]
    assert _train(argv) == 2
    assert "--resume:" in capsys.readouterr().err
    assert not list(run.rglob(".*.tmp")) and not list(run.rglob(".ppo_*"))


@pytest.mark.parametrize(
    ("change", "option"),
    [
        (["--hp", "learning_rate=1e-3"], "--hp learning_rate"),
        (["--seed", "3"], "--seed"),
        (["--distribution", "suite"], "--distribution"),
    ],
)
def test_a5_resume_with_other_options_is_refused(run0, tmp_path, capsys, change, option):
    run = _copy(run0, tmp_path / "r")
    before = (run / "config.json").read_text()
    checkpoint = run / "checkpoints" / "ppo_128_steps.zip"
    argv = ["--out", str(run), "--resume", str(checkpoint), "--timesteps", "384", *TINY, *change]
    assert _train(argv) == 2
    assert option in capsys.readouterr().err
    assert (run / "config.json").read_text() == before


def test_c_a_malformed_schedule_on_resume_names_the_file(run0, tmp_path, capsys):
    run = _copy(run0, tmp_path / "r")
    (run / "residual_config.json").write_text("{not json")
    checkpoint = run / "checkpoints" / "ppo_128_steps.zip"
    assert (
        _train(["--out", str(run), "--resume", str(checkpoint), "--timesteps", "384", *TINY]) == 2
    )
    assert "residual_config.json is not readable JSON" in capsys.readouterr().err


def test_a6_a_schedule_with_missing_keys_is_an_error_naming_file_and_key(run0, tmp_path):
    run = _copy(run0, tmp_path / "r")
    (run / "residual_config.json").write_text("{}")
    with pytest.raises(ValueError, match=r"residual_config\.json lacks \['agent_period'"):
        ResidualANNPFTICPolicy(run / "model.zip")
    config = json.loads((run0 / "residual_config.json").read_text())
    del config["scope"]
    (run / "residual_config.json").write_text(json.dumps(config))
    with pytest.raises(ValueError, match=r"lacks \['scope'\]"):
        ResidualANNPFTICPolicy(run / "model.zip")


def test_a6_every_model_is_paired_with_its_own_statistics(run0):
    from forcetrack.train.rl.run_folder import vecnormalize_for

    assert vecnormalize_for(run0 / "final_model.zip") == run0 / "final_vecnormalize.npz"
    assert vecnormalize_for(run0 / "model.zip") == run0 / "vecnormalize.npz"
    best = run0 / "best" / "best_model.zip"
    assert vecnormalize_for(best) == run0 / "best" / "vecnormalize.npz"
    checkpoint = run0 / "checkpoints" / "ppo_128_steps.zip"
    assert vecnormalize_for(checkpoint).name == "ppo_vecnormalize_128_steps.npz"


def test_a7_a_failed_reset_leaves_the_vector_env_needing_a_reset():
    from gymnasium.error import ResetNeeded

    env = gym.make_vec("forcetrack.policies.residual:forcetrack/TwoLinkWallResidual-v0", num_envs=3)
    env.reset(seed=5)
    with pytest.raises(ValueError):
        env.reset(seed=5, options={"l1": [1.0, 1e200, 1.0]})
    with pytest.raises(ResetNeeded):
        env.step(np.zeros((3, 5), np.float32))
    env.reset(seed=5)
    env.step(np.zeros((3, 5), np.float32))


def test_a7_a_failed_reset_does_not_reseed_the_single_env():
    kwargs = {"force_mean_range": (30.0, 70.0), "force_amplitude_range": (0.0, 5.0)}
    reference = gym.make(
        "forcetrack.policies.residual:forcetrack/TwoLinkWallResidual-v0", **kwargs
    ).unwrapped
    reference.reset(seed=1)
    reference.reset()
    env = gym.make(
        "forcetrack.policies.residual:forcetrack/TwoLinkWallResidual-v0", **kwargs
    ).unwrapped
    env.reset(seed=1)
    with pytest.raises(ValueError):
        env.reset(seed=99, options={"l1": 1e200})
    env.reset()  # the generator seeded 1, as if the failed reset had not happened
    assert np.array_equal(env.core.features(), reference.core.features())
    assert env._np_random_seed == reference._np_random_seed


def test_a8_an_evaluation_replaces_the_previous_one_whole(tmp_path, capsys):
    from forcetrack.train import evaluate

    out = tmp_path / "eval"
    out.mkdir()
    (out / "vs_wall_offset.png").write_bytes(b"a plot of another suite")
    (out / ".forcetrack-outputs.json").write_text('{"evaluate": ["vs_wall_offset.png"]}')
    (out / "notes.txt").write_text("the user's own file")
    evaluate.main(["--policy", "annpftic", "--suite", "tiny", "--seeds", "1", "--out", str(out)])
    assert "replaced the previous evaluate output" in capsys.readouterr().err
    assert not (out / "vs_wall_offset.png").exists()
    assert (out / "notes.txt").read_text() == "the user's own file"
    manifest = json.loads((out / ".forcetrack-outputs.json").read_text())
    assert "runs.json" in manifest["evaluate"]


def test_a8_a_failing_move_puts_every_old_file_back(tmp_path, monkeypatch):
    from forcetrack.train import jobs

    (tmp_path / "runs.json").write_text("old runs")
    (tmp_path / "summary.md").write_text("old summary")
    manifest = '{"evaluate": ["runs.json", "summary.md"]}'
    (tmp_path / ".forcetrack-outputs.json").write_text(manifest)
    real = os.replace
    calls = []

    def flaky(src, dst):
        calls.append(dst)
        if Path(dst).name == "summary.md" and ".staging-" in str(src):
            raise OSError("disk full")
        return real(src, dst)

    monkeypatch.setattr(jobs.os, "replace", flaky)
    refused = pytest.raises(ValueError, match=r"disk full.*kept in")
    with refused, jobs.staged_output(tmp_path, "evaluate") as stage:
        (stage / "runs.json").write_text("new")
        (stage / "summary.md").write_text("new")
    assert (tmp_path / "runs.json").read_text() == "old runs"
    assert (tmp_path / "summary.md").read_text() == "old summary"
    (kept,) = tmp_path.glob("evaluate-unsaved-*")  # the finished work survives, named
    assert _visible(kept) == ["runs.json", "summary.md"]
    assert (tmp_path / ".forcetrack-outputs.json").read_text() == manifest


def test_a8_a_second_job_on_a_folder_is_refused_while_the_first_runs(tmp_path, capsys):
    from forcetrack.train import cli

    out = tmp_path / "busy"
    out.mkdir()
    holder = os.open(out, os.O_RDONLY)  # another job's lock
    fcntl.flock(holder, fcntl.LOCK_EX)
    try:
        with pytest.raises(SystemExit) as exit_info:
            cli.main(["evaluate", "--suite", "tiny", "--seeds", "1", "--out", str(out)])
        assert exit_info.value.code == 2
        assert "is in use by another job" in capsys.readouterr().err
        argv = ["--out", str(out), "--timesteps", "128", *TINY]
        assert _train(argv) == 2  # train takes the same lock
        assert "is in use by another job" in capsys.readouterr().err
    finally:
        os.close(holder)


def test_a8_a_release_replaces_the_previous_release_whole(run0, tmp_path):
    from forcetrack.train.study.report import release

    seed = _copy(run0, tmp_path / "seed_0")
    (seed / "validation.json").write_text("{}")
    target = tmp_path / "release"
    target.mkdir()
    (target / "vecnormalize.npz").write_bytes(b"the previous release's statistics")
    (target / "vecnormalize.pkl").write_bytes(b"an old pickle")
    listed = {"release": ["vecnormalize.npz", "vecnormalize.pkl"]}
    (target / ".forcetrack-outputs.json").write_text(json.dumps(listed))
    release(seed, target)
    assert (target / "vecnormalize.npz").read_bytes() == (seed / "vecnormalize.npz").read_bytes()
    assert not (target / "vecnormalize.pkl").exists()  # the older release's file is gone
    (seed / "command.txt").unlink()  # a record file the next seed lacks: not left from this one
    release(seed, target)
    assert not (target / "command.txt").exists()
    (seed / "vecnormalize.npz").unlink()
    with pytest.raises(ValueError, match=r"lacks \['vecnormalize.npz'\]"):
        release(seed, target)
    ResidualANNPFTICPolicy(target / "model.zip")


def test_a8_sigterm_leaves_no_staging_folder_and_no_traceback(tmp_path):
    script = (
        "import os, signal, sys, argparse\n"
        "from pathlib import Path\n"
        "from train.jobs import run_cli, staged_output\n"
        "def job(args):\n"
        "    with staged_output(Path(sys.argv[1])) as stage:\n"
        "        (stage / 'half.json').write_text('{')\n"
        "        os.kill(os.getpid(), signal.SIGTERM)\n"
        "        raise AssertionError('not interrupted')\n"
        "sys.exit(run_cli(argparse.ArgumentParser(prog='job'), [], job))\n"
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, "-c", script, str(tmp_path)], capture_output=True,
                          text=True, env=env, timeout=120)  # fmt: skip
    assert done.returncode == 130, done.stderr
    assert done.stderr.strip() == "job: interrupted"
    assert list(tmp_path.iterdir()) == []


def test_a8_ctrl_c_in_train_prints_no_traceback(tmp_path, monkeypatch, capsys):
    from stable_baselines3.common.callbacks import BaseCallback

    from forcetrack.train.rl import train_residual

    class Interrupt(BaseCallback):
        def _on_step(self) -> bool:
            raise KeyboardInterrupt

    original = train_residual._make_callbacks
    monkeypatch.setattr(
        train_residual, "_make_callbacks", lambda *a, **k: [*original(*a, **k), Interrupt()]
    )
    assert _train(["--out", str(tmp_path / "r"), "--timesteps", "1024", *TINY]) == 130
    captured = capsys.readouterr()
    assert "--resume" in captured.out and "Traceback" not in captured.err


# ================================================================ B. no code from files
MARKER_CODE = "import pathlib; pathlib.Path({path!r}).write_text('ran')"


class _Evil:
    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f'{sys.executable} -c "{MARKER_CODE.format(path=str(self.marker))}"',))


def _evil_model(source: Path, target: Path, marker: Path, key: str) -> None:
    """``source``'s model.zip with ``data[key]`` replaced by a pickle that runs os.system."""
    with zipfile.ZipFile(source) as archive:
        members = {name: archive.read(name) for name in archive.namelist()}
    data = json.loads(members["data"])
    payload = base64.b64encode(pickle.dumps(_Evil(marker))).decode()
    data[key] = {":type:": "<class 'function'>", ":serialized:": payload}
    members["data"] = json.dumps(data).encode()
    with zipfile.ZipFile(target, "w") as archive:
        for name, content in members.items():
            archive.writestr(name, content)


@pytest.mark.parametrize("key", ["lr_schedule", "clip_range", "observation_space", "evil"])
def test_b_a_pickle_in_model_zip_runs_nothing(run0, tmp_path, key):
    run = _copy(run0, tmp_path / "r")
    marker = tmp_path / "marker"
    _evil_model(run0 / "model.zip", run / "model.zip", marker, key)
    try:
        ResidualANNPFTICPolicy(run / "model.zip")
    except ValueError as error:  # refused: an unknown pickled entry, or a space that is no Box
        assert key in ("evil", "observation_space"), error
        assert key != "evil" or "pickled entries ['evil']" in str(error)
    else:
        assert key in ("lr_schedule", "clip_range")  # replaced, never unpickled
    assert not marker.exists()
    # The check is not vacuous: SB3's own load runs the payload.
    if key == "lr_schedule":
        from stable_baselines3 import PPO

        PPO.load(str(run / "model.zip"))
        assert marker.exists()


def test_b_a_pickle_as_statistics_runs_nothing(run0, tmp_path, capsys):
    run = _copy(run0, tmp_path / "r")
    marker = tmp_path / "marker"
    # An .npz whose array is a pickled object.
    evil = np.empty(1, dtype=object)
    evil[0] = _Evil(marker)
    with open(run / "vecnormalize.npz", "wb") as handle:
        np.savez(handle, obs_mean=evil)
    with pytest.raises(ValueError, match=r"vecnormalize\.npz"):
        ResidualANNPFTICPolicy(run / "model.zip")
    # A pickled VecNormalize, as older runs wrote: refused, not loaded.
    (run / "vecnormalize.pkl").write_bytes(pickle.dumps(_Evil(marker)))
    with pytest.raises(ValueError, match="is a pickle"):
        ResidualANNPFTICPolicy(run / "model.zip", vecnormalize_path=run / "vecnormalize.pkl")
    # train --resume on poisoned checkpoint statistics
    stats = run / "checkpoints" / "ppo_vecnormalize_128_steps.npz"
    shutil.copyfile(run / "vecnormalize.npz", stats)
    checkpoint = run / "checkpoints" / "ppo_128_steps.zip"
    assert (
        _train(["--out", str(run), "--resume", str(checkpoint), "--timesteps", "384", *TINY]) == 2
    )
    assert not marker.exists()


def test_b_the_released_agent_acts_as_before_the_conversion():
    """results/residual/vecnormalize.npz was converted from the committed pickle: the agent's
    actions on 400 observations and a 1.5 s closed loop are those recorded with the pickle."""
    recorded = np.load(ROOT / "tests" / "data" / "released_agent_actions.npz")
    policy = ResidualANNPFTICPolicy(ROOT / "results" / "residual" / "model.zip", forward="torch")
    feats = np.random.default_rng(0).normal(size=(400, policy.core.observation_dim)) * 3
    norm = policy.normalize(feats)
    actions = np.stack([policy._agent(norm[i : i + 1], True) for i in range(400)]).reshape(400, -1)
    assert np.array_equal(actions, recorded["acts"])
    env = gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0", wall_stiffness=3000.0)
    obs, _ = env.reset(seed=0)
    policy.reset()
    torques = []
    for _ in range(len(recorded["torques"])):
        torque, _ = policy.predict(obs)
        torques.append(torque)
        obs, *_ = env.step(torque)
    assert np.array_equal(np.array(torques), recorded["torques"])
    assert not (ROOT / "results" / "residual" / "vecnormalize.pkl").exists()
