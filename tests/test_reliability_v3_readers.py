"""Reliability v3, B: every crafted file or plug-in is one line naming it, never a traceback;
values out of range are refused. Each test is a reproducer of the fuzzing round (it failed
before the change)."""

from __future__ import annotations

import io
import json
import math
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest

from forcetrack.policies.residual.agent import ResidualANNPFTICPolicy
from forcetrack.policies.residual.saved import read_normalization

TINY = [
    "--no-progress-bar", "--eval-freq", "128", "--checkpoint-freq", "128", "--hp", "n_envs=2",
    "--hp", "n_steps=64", "--hp", "batch_size=64", "--hp", "n_epochs=1",
]  # fmt: skip
DEEP = "[" * 100_000 + "]" * 100_000


@pytest.fixture(scope="module")
def run0(tmp_path_factory) -> Path:
    from forcetrack.train.rl import train_residual

    out = tmp_path_factory.mktemp("v3b") / "r0"
    assert train_residual.main(["--out", str(out), "--timesteps", "256", *TINY]) == 0
    return out


def _copy(run: Path, target: Path) -> Path:
    shutil.copytree(run, target)
    return target


def _one_line(error: pytest.ExceptionInfo, *names: str) -> str:
    text = str(error.value)
    assert "\n" not in text and all(name in text for name in names), text
    return text


# ------------------------------------------------------------------------ vecnormalize.npz
def _stats_with(run: Path, target: Path, **changes) -> Path:
    with np.load(run / "vecnormalize.npz") as data:
        arrays = {key: data[key] for key in data.files}
    arrays.update(changes)
    np.savez(target, **arrays)
    return target


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"clip_obs": np.ones(3)}, "clip_obs must be one number"),
        ({"obs_mean": np.array(["a", "b"])}, "obs_mean must be real numbers"),
        ({"obs_var": np.full(28, np.nan)}, "obs_var must be finite"),
        ({"clip_obs": np.float64(np.nan)}, "clip_obs must be finite"),
        ({"clip_obs": np.float64(-1.0)}, "clip_obs must be in (0.0"),
        ({"norm_obs": np.array("False")}, "norm_obs must be a boolean"),
        ({"obs_mean": np.zeros(28, complex)}, "obs_mean must be real numbers"),
        ({"gamma": np.float64(2.0)}, "gamma must be in [0.0, 1.0]"),
    ],
)
def test_b_bad_statistics_are_one_line_naming_file_and_key(run0, tmp_path, changes, message):
    path = _stats_with(run0, tmp_path / "vecnormalize.npz", **changes)
    with pytest.raises(ValueError, match=None) as error:
        read_normalization(path)
    assert message in _one_line(error, str(path))


def test_b_a_member_without_npy_is_one_line(run0, tmp_path):
    path = tmp_path / "vecnormalize.npz"
    shutil.copy(run0 / "vecnormalize.npz", path)
    with zipfile.ZipFile(path, "a") as archive:
        archive.writestr("raw_member", b"not an array")
    with pytest.raises(ValueError) as error:
        read_normalization(path)
    assert "are not .npy arrays" in _one_line(error, str(path), "raw_member")


# ------------------------------------------------------------------ residual_config.json
@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda c: DEEP, "nested too deeply"),
        (lambda c: b"\xff\xfe{}", "is not UTF-8 text"),
        (lambda c: {**c, "agent_period": "20"}, "agent_period must be a positive integer"),
        (lambda c: {**c, "agent_period": 10**30}, "agent_period must be at most 10000"),
        (lambda c: {**c, "action": {**c["action"], "up": [1e308] * 5}}, "action.up must be in"),
        (lambda c: {**c, "action": [1, 2]}, "action must be an object"),
        (lambda c: {**c, "action": {**c["action"], "up": "22222"}}, "action.up must be 5"),
        (lambda c: {**c, "scope": ["contact"]}, "scope must be one of"),
        # observation_fields must be the layout the schedule builds
        (lambda c: {k: v for k, v in c.items() if k != "observation_fields"}, "must be the list"),
        (lambda c: {**c, "observation_fields": c["observation_fields"][:-1]}, "missing ['prev"),
        (lambda c: {**c, "observation_fields": [*c["observation_fields"], "x"]}, "extra ['x']"),
        (lambda c: {**c, "observation_fields": ["f", *c["observation_fields"][1:]]}, "extra"),
        (lambda c: {**c, "observation_fields": c["observation_fields"][::-1]}, "another order"),
        (lambda c: {**c, "observation_fields": "force_error"}, "observation_fields must be"),
        (lambda c: {**c, "algo": ["ppo"]}, "algo must be one of"),  # was unhashable TypeError
        (lambda c: {**c, "algo": "x"}, "algo must be one of"),  # named no file
    ],
)
def test_b_a_bad_schedule_names_the_file_and_key(run0, tmp_path, edit, message):
    run = _copy(run0, tmp_path / "r")
    config = json.loads((run / "residual_config.json").read_text())
    value = edit(config)
    target = run / "residual_config.json"
    if isinstance(value, bytes):
        target.write_bytes(value)
    else:
        target.write_text(value if isinstance(value, str) else json.dumps(value))
    with pytest.raises(ValueError) as error:
        ResidualANNPFTICPolicy(run / "model.zip")
    assert message in _one_line(error, "residual_config.json")


@pytest.mark.parametrize(
    ("config", "message"),
    [
        ({"run": 5}, "has no positive run.timesteps"),
        (DEEP, "nested too deeply"),
    ],
)
def test_b_a_bad_run_config_on_resume_names_the_file(run0, tmp_path, capsys, config, message):
    from forcetrack.train.rl import train_residual

    run = _copy(run0, tmp_path / "r")
    (run / "config.json").write_text(config if isinstance(config, str) else json.dumps(config))
    checkpoint = run / "checkpoints" / "ppo_128_steps.zip"
    assert train_residual.main(["--resume", str(checkpoint), *TINY]) == 2
    err = capsys.readouterr().err
    assert message in err and "config.json" in err and "Traceback" not in err, err


def test_b_an_env_block_of_another_type_is_one_line(run0, tmp_path, capsys):
    from forcetrack.train.rl import train_residual

    run = _copy(run0, tmp_path / "r")
    config = json.loads((run / "config.json").read_text())
    config["run"]["env"] = [1, 2]
    (run / "config.json").write_text(json.dumps(config))
    checkpoint = run / "checkpoints" / "ppo_128_steps.zip"
    assert train_residual.main(["--resume", str(checkpoint), "--timesteps", "384", *TINY]) == 2
    err = capsys.readouterr().err
    assert "--resume:" in err and "--env" in err and "Traceback" not in err, err


def test_b_resume_refuses_a_run_whose_observation_fields_differ(run0, tmp_path, capsys):
    from forcetrack.train.rl import train_residual

    run = _copy(run0, tmp_path / "r")
    config = json.loads((run / "residual_config.json").read_text())
    config["observation_fields"] = config["observation_fields"][:-1]
    (run / "residual_config.json").write_text(json.dumps(config))
    checkpoint = run / "checkpoints" / "ppo_128_steps.zip"
    assert train_residual.main(["--resume", str(checkpoint), "--timesteps", "384", *TINY]) == 2
    err = capsys.readouterr().err
    assert "observation_fields" in err and "Traceback" not in err, err
    assert len(err.strip().splitlines()) == 1, err


def test_b_a_model_whose_data_is_nested_too_deeply_is_one_line(run0, tmp_path):
    # Before: a RecursionError traceback (the fuzz round's model.zip "data" of 100,000 brackets).
    run = _copy(run0, tmp_path / "r")
    with zipfile.ZipFile(run0 / "model.zip") as archive:
        members = {name: archive.read(name) for name in archive.namelist()}
    members["data"] = b"[" * 100_000 + b"]" * 100_000
    with zipfile.ZipFile(run / "model.zip", "w") as archive:
        for name, data in members.items():
            archive.writestr(name, data)
    with pytest.raises(ValueError) as error:
        ResidualANNPFTICPolicy(run / "model.zip")
    assert "nested too deeply" in _one_line(error, str(run / "model.zip"))


def test_b_a_crafted_pth_does_not_advise_weights_only_false(run0, tmp_path):
    run = _copy(run0, tmp_path / "r")
    with zipfile.ZipFile(run0 / "model.zip") as archive:
        members = {name: archive.read(name) for name in archive.namelist()}
    import fractions

    import torch

    buffer = io.BytesIO()
    torch.save({"weights": fractions.Fraction(1, 3)}, buffer)  # an object torch's loader refuses
    members["policy.pth"] = buffer.getvalue()
    with zipfile.ZipFile(run / "model.zip", "w") as archive:
        for name, data in members.items():
            archive.writestr(name, data)
    with pytest.raises(ValueError) as error:
        ResidualANNPFTICPolicy(run / "model.zip")
    text = _one_line(error, str(run / "model.zip"))
    assert "weights_only" not in text and "objects other than tensors" in text


# -------------------------------------------------------------------------- report
@pytest.mark.parametrize(
    "content", ["[]", '[{"policy": ["a"], "scenario": 1}]', DEEP, "5", '{"seeds": []}']
)
def test_b_report_on_crafted_results_is_one_line(tmp_path, capsys, content):
    from forcetrack.train import report

    root = tmp_path / "root"
    shutil.copytree(report.ROOT / "results", root / "results")
    for name in ("eval_dynamic/runs.json", "residual_study/summary.json"):
        (root / "results" / name).write_text(content)
    code = None
    try:
        code = report.main(["--check", "--root", str(root)])
    except SystemExit as exit_info:
        code = exit_info.code
    err = capsys.readouterr().err
    assert code in (1, 2) and "Traceback" not in err and len(err.strip().splitlines()) <= 2, err


# -------------------------------------------------------------------------- plug-ins
PLUGINS = """
import numpy as np


class _Base:
    def reset(self, n_envs=None):
        pass


class BareNone(_Base):
    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return None


class Triple(_Base):
    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return np.zeros(np.shape(observation)[:-1] + (2,)), None, None


class RaisesInPredict(_Base):
    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        raise ValueError("a bug in the plug-in")


class RaisesInReset(_Base):
    def reset(self, n_envs=None):
        raise RuntimeError("reset broke")

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return np.zeros(np.shape(observation)[:-1] + (2,)), None


class Complex(_Base):
    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return np.zeros(np.shape(observation)[:-1] + (2,), complex) + 1j, None


class WrongShape(_Base):
    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return np.zeros(3), None


class ExitsZero(_Base):
    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        raise SystemExit(0)


class RaisesKeyboardInterrupt(_Base):
    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        raise KeyboardInterrupt("the plug-in's own")


class Custom(BaseException):
    pass


class RaisesBaseException(_Base):
    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        raise Custom("not an Exception")


class DiesInPredict(_Base):
    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        import os

        os._exit(3)


class KilledInPredict(_Base):
    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        import os
        import signal

        os.kill(os.getpid(), signal.SIGKILL)


class InitExits(_Base):
    def __init__(self):
        raise SystemExit(0)

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return np.zeros(np.shape(observation)[:-1] + (2,)), None


class TraceBad(_Base):
    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return np.zeros(np.shape(observation)[:-1] + (2,)), None

    def trace(self):
        return "not a trace"


class CtrlC(_Base):
    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        import os
        import signal

        os.kill(os.getpid(), signal.SIGINT)  # a real Ctrl-C, as the terminal sends it
        return np.zeros(np.shape(observation)[:-1] + (2,)), None
"""


@pytest.fixture
def plugins(tmp_path, monkeypatch):
    (tmp_path / "v3plugins.py").write_text(PLUGINS)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setenv("PYTHONPATH", str(tmp_path))  # the workers are spawned processes
    return "v3plugins"


@pytest.mark.parametrize(
    ("name", "message"),
    [
        ("BareNone", "predict must return (action, state), got NoneType"),
        ("Triple", "predict must return (action, state), got a 3-tuple"),
        ("RaisesInPredict", "predict raised ValueError: a bug in the plug-in"),
        ("RaisesInReset", "reset raised RuntimeError: reset broke"),
        ("Complex", "complex torque"),
        ("WrongShape", "predict returned shape (3,)"),
        # a BaseException is the plug-in's failure too (SystemExit(0) ended the job with rc 0)
        ("ExitsZero", "predict raised SystemExit: 0"),
        ("RaisesKeyboardInterrupt", "predict raised KeyboardInterrupt: the plug-in's own"),
        ("RaisesBaseException", "predict raised Custom: not an Exception"),
        # fuzz round: SystemExit(0) in __init__ ended with rc 0; a str trace was a traceback
        ("InitExits", "building it with no arguments failed (it raised SystemExit: 0)"),
        ("TraceBad", "trace() must return a ControllerTrace"),
    ],
)
@pytest.mark.parametrize("backend", ["processes", "vector"])
def test_b_a_bad_plugin_is_one_line_naming_it(plugins, tmp_path, capsys, name, message, backend):
    _one_error_line(tmp_path, capsys, name, message, backend)


def _one_error_line(tmp_path, capsys, name, message, backend, code=2):
    from forcetrack.train import cli

    spec = f"v3plugins:{name}"
    argv = ["evaluate", "--policy", spec, "--suite", "tiny", "--seeds", "1", "--workers", "2",
            "--backend", backend, "--no-plots", "--out", str(tmp_path / "o")]  # fmt: skip
    try:
        status = cli.main(argv)
    except SystemExit as exit_info:
        status = exit_info.code
    assert status == code
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if "error:" in line or "interrupted" in line]
    assert len(lines) == 1 and "Traceback" not in err, err
    assert spec in lines[0] and message in lines[0], lines[0]


def test_b_a_plugin_module_that_exits_on_import_is_one_line(plugins, tmp_path, capsys):
    # Before: a module raising SystemExit(0) while imported ended evaluate with rc 0, silently.
    (tmp_path / "v3exits.py").write_text("raise SystemExit(0)\n")
    from forcetrack.train import cli

    argv = ["evaluate", "--policy", "v3exits:X", "--suite", "tiny", "--seeds", "1", "--no-plots",
            "--out", str(tmp_path / "o")]  # fmt: skip
    with pytest.raises(SystemExit) as exit_info:
        cli.main(argv)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert "v3exits:X" in err and "cannot import 'v3exits' (it raised SystemExit" in err, err


@pytest.mark.parametrize("name", ["DiesInPredict", "KilledInPredict"])
def test_b_a_plugin_whose_worker_dies_is_one_line_naming_it(plugins, tmp_path, capsys, name):
    # A BrokenProcessPool traceback before: the dead worker's job is named from what it started.
    _one_error_line(tmp_path, capsys, name, "the worker process running it died", "processes")


def test_b_a_real_ctrl_c_inside_a_plugin_still_interrupts(plugins, tmp_path, capsys):
    import signal

    from forcetrack.train import cli

    # Python's own Ctrl-C handler, as in a terminal: a test run started in the background by a
    # non-interactive shell inherits SIGINT ignored, and an ignored SIGINT stays ignored.
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        _real_ctrl_c(cli, tmp_path, capsys)
    finally:
        signal.signal(signal.SIGINT, previous)


def _real_ctrl_c(cli, tmp_path, capsys):

    spec = "v3plugins:CtrlC"
    argv = ["evaluate", "--policy", spec, "--suite", "tiny", "--seeds", "1", "--workers", "1",
            "--backend", "vector", "--no-plots", "--out", str(tmp_path / "o")]  # fmt: skip
    assert cli.main(argv) == 130
    assert "interrupted" in capsys.readouterr().err
    from forcetrack.train.jobs import real_interrupt

    assert real_interrupt()  # no job watches the signals any more: every interrupt is real


# -------------------------------------------------------------------------- memory
def test_b_an_on_policy_buffer_too_large_is_refused_before_any_file(tmp_path, capsys):
    from forcetrack.train.rl import train_residual

    out = tmp_path / "r"
    argv = ["--out", str(out), "--timesteps", "200000000", *TINY[:-6], "--hp", "n_steps=100000000"]
    assert train_residual.main(argv) == 2
    err = capsys.readouterr().err
    assert "GiB for the rollout buffer" in err and "n_steps=100000000" in err, err
    assert not out.exists() or not any(out.iterdir())


# -------------------------------------------------------------------------- surfaces
@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"wall_motion": (0.005, 1e300, 0.0)}, "frequency at most 50 Hz"),
        ({"wall_motion": (1e3, 1.0, 0.0)}, "amplitude must be at most 0.1 m"),
        ({"wall_stiffness_profile": ((-1.0, 1e12), (1.0, 1e12))}, "wall_stiffness_profile"),
        ({"wall_stiffness": 1e-300}, "wall_stiffness must be at least 1 N/m"),  # was accepted
        ({"wall_damping": 10**400}, "wall_damping must be finite"),  # was an OverflowError
        ({"wall_stiffness_profile": ((-1.0, 1e-300), (1.0, 2e3))}, "K_e must be at least 1 N/m"),
        ({"l1": 1e308}, "l1 must be at most 10 m"),  # was "a non-finite reward at reset"
    ],
)
def test_b_surface_keywords_are_bounded_and_named(kwargs, message):
    import gymnasium as gym

    import forcetrack.envs  # noqa: F401

    with pytest.raises(ValueError, match=None) as error:
        gym.make("forcetrack/TwoLinkWall-v0", **kwargs).reset(seed=0)
    assert message in str(error.value), str(error.value)
    if "wall_stiffness_profile" in kwargs:
        assert "wall_stiffness (" not in str(error.value)


def test_b_both_plants_share_the_softest_wall():
    import gymnasium as gym

    pytest.importorskip("mujoco")
    import forcetrack.envs.panda  # noqa: F401

    for env_id in ("forcetrack/TwoLinkWall-v0", "forcetrack/PandaWall-v0"):
        with pytest.raises(ValueError, match="wall_stiffness must be at least 1 N/m"):
            gym.make(env_id, wall_stiffness=0.5).reset(seed=0)


def test_b_the_rows_a_reset_mask_leaves_out_are_checked_too():
    import gymnasium as gym

    import forcetrack.envs  # noqa: F401

    env = gym.make_vec("forcetrack/TwoLinkWall-v0", num_envs=2)
    env.reset(seed=0)
    mask = np.array([True, False])
    with pytest.raises(ValueError, match="wall_stiffness"):
        env.reset(options={"reset_mask": mask, "wall_stiffness": np.array([2000.0, -1.0])})
    env.close()
    assert math.isfinite(2000.0)
