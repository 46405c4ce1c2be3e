"""Reliability v2, continued: C one-line errors (train, jobs, envs), one table for RL methods,
D first contact. Each test is a reproducer of the issue it came from (it failed before the fix)."""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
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


# ============================================================ C. one-line errors (train)
@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--hp", "ent_coef=auto"], "ent_coef must be a finite number, got 'auto'"),
        (["--hp", "gamma=1.5"], "gamma must be in (0, 1]"),
        (["--hp", "gae_lambda=5"], "gae_lambda must be in [0, 1]"),
        (["--hp", "max_grad_norm=0"], "max_grad_norm must be in (0, inf)"),
        (["--hp", "n_envs=1", "--hp", "n_steps=1", "--hp", "batch_size=1"], "batch_size must be"),
        (
            ["--hp", "n_envs=1", "--hp", "n_steps=1", "--hp", "batch_size=2"],
            "larger than one rollout",
        ),
        (["--timesteps", "100"], "less than one ppo rollout"),
        (["--algo", "sac", "--hp", "buffer_size=100000000000"], "GiB for the replay buffer"),
    ],
)
def test_c_bad_hyperparameters_are_refused_before_any_file(tmp_path, capsys, argv, message):
    out = tmp_path / "run"
    assert _train(["--out", str(out), *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1, err
    assert not out.exists()


def test_c_ray_local_mode_ignores_a_stale_cluster_file(monkeypatch):
    """A stale ``ray_current_cluster`` (an earlier ``ray start``) must not make local mode join
    a dead cluster: ``init_ray`` always starts its own Ray (``address="local"``)."""
    ray = pytest.importorskip("ray")
    import tempfile

    from ray._common.utils import get_ray_address_file

    from forcetrack.train.distributed import init_ray

    temp = tempfile.mkdtemp(prefix="r", dir="/tmp")  # short: Ray's socket paths are limited
    monkeypatch.setenv("RAY_TMPDIR", temp)
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    stale = Path(get_ray_address_file(None))
    assert stale.parent.parent == Path(temp)  # the file ray.init() would read is ours
    stale.parent.mkdir(parents=True, exist_ok=True)
    stale.write_text("127.0.0.1:1")
    try:
        init_ray(num_cpus=2)
        assert ray.is_initialized()
        assert ray.cluster_resources().get("CPU") == 2
    finally:
        ray.shutdown()
        shutil.rmtree(temp, ignore_errors=True)


def test_c_an_unreachable_address_fails_fast_naming_it():
    import time

    from forcetrack.train.distributed import check_address

    start = time.monotonic()
    with pytest.raises(ValueError, match=r"--address 127\.0\.0\.1:1: no Ray cluster"):
        check_address("127.0.0.1:1", timeout=5.0)
    assert time.monotonic() - start < 30


def test_c_a_failed_trial_is_one_error_line_without_tunes_output(tmp_path):
    """A trial that raises inside its trainable: one ``error:`` line on stderr naming it, no
    traceback, no Tune tables (status, error files, worker output) on either stream; --out kept.
    In a subprocess, so that what Ray's processes write to the terminal is seen too."""
    pytest.importorskip("ray")
    out = tmp_path / "study"
    out.mkdir()
    (out / "seeds.json").write_text('{"seeds": {}}\n')
    (out / ".forcetrack-outputs.json").write_text('{"sweep seeds": ["seeds.json"]}')
    script = (
        "import sys\n"
        "from train.study import sweep\n"
        "def broken_trial(config):\n"
        "    raise RuntimeError('boom in the trainable')\n"
        "sweep.seed_trial = broken_trial\n"
        "sys.exit(sweep.main(['seeds', '--seeds', '0', '--timesteps', '1024', '--eval-freq',\n"
        "    '512', '--checkpoint-freq', '512', '--hp', 'n_envs=4', '--hp', 'n_steps=64',\n"
        "    '--hp', 'batch_size=64', '--num-cpus', '2', '--storage', sys.argv[1],\n"
        "    '--out', sys.argv[2]]))\n"
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, "-c", script, str(tmp_path / "ray"), str(out)],
                          capture_output=True, text=True, env=env, timeout=300)  # fmt: skip
    assert done.returncode != 0
    # First-run numba progress lines may precede it; nothing else may.
    lines = [x for x in done.stderr.splitlines() if not x.startswith("forcetrack: compiling")]
    assert len(lines) == 1, done.stderr
    assert "error:" in lines[0] and "boom in the trainable" in lines[0]
    assert "0 of 1 seeds finished" in lines[0]
    both = done.stdout + done.stderr
    for tune_output in ("Traceback", "\x1b[", "Trial status", "errored", "Error file", "╭"):
        assert tune_output not in both, both
    assert (out / "seeds.json").read_text() == '{"seeds": {}}\n'
    assert sorted(p.name for p in out.iterdir()) == [".forcetrack-outputs.json", "seeds.json"]


def test_c_evaluate_refuses_a_policy_twice_and_labels_that_collide(tmp_path, capsys):
    from forcetrack.train import cli

    for policies, message in (
        (["aftic", "aftic"], "aftic is given twice"),
        ([str(tmp_path / "x/a/model.zip"), str(tmp_path / "y/a/model.zip")], "labelled 'a/model'"),
    ):
        with pytest.raises(SystemExit) as exit_info:
            cli.main(["evaluate", "--policy", *policies, "--out", str(tmp_path / "o")])
        assert exit_info.value.code == 2
        assert message in capsys.readouterr().err


# ====================================================== §4. one table for RL methods
def test_a_new_rl_method_is_one_table_entry(tmp_path):
    """Registering an entry is all a consumer needs: options, validation, model, checkpoints,
    loading (here a PPO alias with its own config class)."""
    import dataclasses

    from forcetrack.policies.residual import algorithms
    from forcetrack.train.rl import train_residual
    from forcetrack.train.rl.config import RunConfig, algo_config

    @dataclasses.dataclass
    class DummyConfig(algorithms.PPOConfig):
        """PPO under another name."""

    entry = algorithms.register(
        dataclasses.replace(algorithms.ALGORITHMS["ppo"], name="dummy", config=DummyConfig)
    )
    try:
        assert isinstance(algo_config("dummy", {"n_steps": 32}), DummyConfig)
        RunConfig(algo="dummy")
        with pytest.raises(ValueError, match="gamma must be in"):
            algo_config("dummy", {"gamma": 2.0})
        parser = train_residual.build_parser()
        assert parser.parse_args(["--algo", "dummy"]).algo == "dummy"
        out = tmp_path / "dummy"
        assert _train(["--out", str(out), "--algo", "dummy", "--timesteps", "128", *TINY]) == 0
        assert (out / "checkpoints" / "dummy_128_steps.zip").is_file()
        assert json.loads((out / "residual_config.json").read_text())["algo"] == "dummy"
        policy = ResidualANNPFTICPolicy(out / "model.zip")
        assert policy.core.action_dim == 5
        assert entry.rollout_steps(DummyConfig(n_envs=2, n_steps=64, batch_size=64)) == 128
    finally:
        del algorithms.ALGORITHMS["dummy"]
    with pytest.raises(ValueError, match=r"algo must be one of \['ppo', 'recurrent-ppo', 'sac'\]"):
        RunConfig(algo="dummy")


def test_the_table_is_read_by_every_consumer():
    """No consumer names an algorithm in a branch of its own (the 8 branches of issue 19 §4)."""
    consumers = [
        "train/rl/config.py", "train/rl/model.py", "train/rl/train_residual.py",
        "policies/residual/agent.py", "policies/residual/saved.py",
    ]  # fmt: skip
    for path in consumers:
        text = (ROOT / path).read_text()
        for literal in ('"ppo"', '"sac"', "PPO(", "SAC(", "import PPO", "import SAC"):
            assert literal not in text.replace('default="ppo"', ""), (path, literal)


# ========================================================= C. one-line errors (jobs, envs)
PLUGINS = """
import numpy as np


class Raises:
    def __init__(self):
        raise RuntimeError("no licence")


class NeedsArgs:
    def __init__(self, gain):
        self.gain = gain


class _Base:
    def reset(self, n_envs=None):
        pass


class ReturnsNone(_Base):
    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return None, None


class ReturnsNaN(_Base):
    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return np.full(np.shape(observation)[:-1] + (2,), np.nan), None


class NoBatchReset:
    def reset(self):
        pass

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return np.zeros(np.shape(observation)[:-1] + (2,)), None
"""


@pytest.fixture
def plugins(tmp_path, monkeypatch):
    (tmp_path / "relplugins.py").write_text(PLUGINS)
    monkeypatch.syspath_prepend(str(tmp_path))
    return "relplugins"


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["rollout", "--seed", "-1"], "--seed: must be an integer >= 0"),
        (["reproduce", "--seed", "-5"], "--seed: must be an integer >= 0"),
        (["evaluate", "--policy", ":"], "policy ':' must be package.module:Class"),
        (["evaluate", "--policy", ".rel:X"], "policy '.rel:X' must be package.module:Class"),
        (["evaluate", "--policy", "relplugins:Raises"], "(it raised RuntimeError: no licence)"),
        (["evaluate", "--policy", "relplugins:NeedsArgs"], "building it with no arguments failed"),
    ],
)
def test_c_bad_seeds_and_policy_specs_are_one_line_errors(plugins, tmp_path, capsys, argv, message):
    from forcetrack.train import cli

    with pytest.raises(SystemExit) as exit_info:
        cli.main([*argv, "--out", str(tmp_path / "o")] if argv[0] != "rollout" else argv)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err, err


@pytest.mark.parametrize(
    ("policy", "backend", "message"),
    [
        ("relplugins:ReturnsNone", "processes", "predict returned None"),
        ("relplugins:ReturnsNaN", "processes", "non-finite torque"),
        ("relplugins:ReturnsNaN", "vector", "non-finite torque"),
        ("relplugins:NoBatchReset", "vector", "reset() takes no n_envs"),
    ],
)
def test_c_a_bad_plugin_is_named_with_its_scenario_and_seed(plugins, policy, backend, message):
    from forcetrack.train.evaluate import evaluate
    from forcetrack.train.scenarios import get_suite

    with pytest.raises(ValueError, match=__import__("re").escape(message)) as error:
        evaluate([policy], get_suite("tiny"), seeds=1, workers=1, progress=False, backend=backend)
    assert policy in str(error.value)
    if "reset()" not in message:
        assert "scenario " in str(error.value) and "seed 1000" in str(error.value)


def test_c_residual_env_options_are_checked_naming_the_field():
    from forcetrack.policies import ANNPFTICPolicy

    for bad in ("x", {}):
        with pytest.raises(ValueError, match="controller_config must be a ControllerConfig"):
            gym.make(
                "forcetrack.policies.residual:forcetrack/TwoLinkWallResidual-v0",
                controller_config=bad,
            )
        with pytest.raises(ValueError, match="controller_config must be a ControllerConfig"):
            gym.make_vec(
                "forcetrack.policies.residual:forcetrack/TwoLinkWallResidual-v0",
                num_envs=2,
                controller_config=bad,
            )
    with pytest.raises(ValueError, match="config must be a ControllerConfig"):
        ANNPFTICPolicy({})
    with pytest.raises(ValueError, match=r"dt=10 s is too long a control step"):
        gym.make("forcetrack.policies.residual:forcetrack/TwoLinkWallResidual-v0", dt=10.0).reset(
            seed=0
        )
    with pytest.raises(ValueError, match="autoreset_mode must be"):
        gym.make_vec(
            "forcetrack.policies.residual:forcetrack/TwoLinkWallResidual-v0",
            num_envs=2,
            autoreset_mode="same",
        )
    single = gym.make("forcetrack.policies.residual:forcetrack/TwoLinkWallResidual-v0")
    single.reset(seed=0)
    with pytest.raises(ValueError, match="action must be numbers"):
        single.step(np.ones(5, dtype=bool))
    vector = gym.make_vec(
        "forcetrack.policies.residual:forcetrack/TwoLinkWallResidual-v0", num_envs=2
    )
    vector.reset(seed=0)
    with pytest.raises(ValueError, match="actions must be numbers"):
        vector.step(np.ones((2, 5), dtype=bool))
    # Seeds: one rule for the single and the vector envs (numpy ints yes, bools no).
    for env in (single, vector, gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0")):
        env.reset(seed=np.int64(3))
        with pytest.raises(gym.error.Error, match=r"[Ss]eed must be"):
            env.reset(seed=True)


# ================================================================== D. first contact
def test_d_help_texts_show_no_rst_markup():
    from forcetrack.train import cli

    parser = cli.build_parser()
    jobs = parser._subparsers._group_actions[0].choices
    for name, job in jobs.items():
        text = job.format_help()
        assert "``" not in text, name
    sweep_help = jobs["sweep"].format_help()
    undocumented = [a.dest for a in jobs["sweep"]._actions if not a.help]
    assert not undocumented  # every option of sweep says what it does
    assert "(default: [0, 1, 2, 3, 4])" in sweep_help.replace("\n", " ").replace("  ", " ")


def test_d_one_seed_is_singular_and_no_contact_is_a_dash(tmp_path):
    from forcetrack.train.evaluate import summarize, sweep_overview, write_outputs
    from forcetrack.train.scenarios import get_suite

    run = {"policy": "p", "scenario": "nominal_case1", "seed": 1000, "rms_force_error_N": math.nan}
    run.update(dict.fromkeys(
        ("overshoot_pct", "settling_time_s", "rms_y_error_contact_mm",
         "peak_torque_after_0.5s_Nm"), math.nan,
    ))  # fmt: skip
    from forcetrack.train.metrics import FAILURE_FLAGS

    run.update(dict.fromkeys(FAILURE_FLAGS, False))
    assert "nan" not in sweep_overview(summarize([run]), get_suite("default"))
    write_outputs([run], get_suite("tiny"), tmp_path, plots=False)
    assert "over 1 seed\n" in (tmp_path / "summary.md").read_text()


def test_d_the_first_compilation_names_each_kernel(capsys, monkeypatch):
    import numba

    from forcetrack.envs import jit_cache

    @numba.njit
    def fresh_kernel(x):
        return x + 1.0

    monkeypatch.setitem(jit_cache._progress, "on", True)
    entry = jit_cache.entry_point(fresh_kernel, 1.0)
    assert entry(1.0) == 2.0
    err = capsys.readouterr().err
    assert "compiling kernel" in err and "fresh_kernel" in err


def test_a8_the_outputs_list_cannot_remove_files_outside_the_folder(tmp_path):
    from forcetrack.train.jobs import staged_output

    out, outside = tmp_path / "out", tmp_path / "precious.txt"
    out.mkdir()
    outside.write_text("keep me")
    (out / ".forcetrack-outputs.json").write_text(json.dumps({"evaluate": ["../precious.txt"]}))
    with (
        pytest.raises(
            ValueError, match=r"outputs\.json: \['evaluate'\]\[0\] must be a path inside"
        ),
        staged_output(out, "evaluate") as stage,
    ):
        (stage / "runs.json").write_text("[]")
    assert outside.read_text() == "keep me"


def test_c_the_rollouts_finished_before_a_bad_plugin_are_kept(plugins, tmp_path, capsys):
    from forcetrack.train import cli

    out = tmp_path / "eval"
    argv = ["evaluate", "--policy", "annpftic", "relplugins:ReturnsNone", "--suite", "tiny",
            "--seeds", "1", "--workers", "1", "--out", str(out)]  # fmt: skip
    with pytest.raises(SystemExit) as exit_info:
        cli.main(argv)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert "relplugins:ReturnsNone" in err and "2 finished rollouts kept" in err, err
    kept = json.loads((out / "runs.partial.json").read_text())
    assert [r["policy"] for r in kept] == ["annpftic", "annpftic"]
    assert not (out / "runs.json").exists()  # the evaluation itself: all or nothing
