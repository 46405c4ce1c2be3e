"""The committed results still hold: ``results/metrics.json`` is what a fresh ``forcetrack
reproduce`` computes, and the released residual agent (``results/residual``) loads and runs."""

from __future__ import annotations

import base64
import json
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from forcetrack.train.reproduce import ReproduceConfig, reproduce

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.slow
def test_committed_metrics_match_a_fresh_reproduction(tmp_path):
    reproduce(ReproduceConfig(out=tmp_path, figures=False))
    for name in ("metrics.json", "metrics.md"):
        fresh = (tmp_path / name).read_text()
        committed = (ROOT / "results" / name).read_text()
        # Text equality: the JSON of the same floats is the same text, NaN included.
        assert fresh == committed, f"results/{name} is stale: run `make reproduce OUT=results`"
    assert json.loads((tmp_path / "metrics.json").read_text()).keys() == {"case1", "case2"}


def test_no_committed_file_is_ignored_by_git():
    """A committed file that .gitignore also matches (results/metrics.* once) is a trap: edits of
    it are easy to miss and a fresh copy of the ignore rules would drop it."""
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    listed = subprocess.run(
        ["git", "ls-files", "--cached", "--ignored", "--exclude-standard"],
        cwd=ROOT, capture_output=True, text=True, check=True,
    ).stdout.split()  # fmt: skip
    assert listed == []


AGENT = ROOT / "results" / "residual" / "model.zip"
# Where the residual-RL code lived when the agent was saved (now policies.residual_* and
# train.rl.train_residual, train.residual_*).
# The modules the committed agent was saved from (``policies.residual`` is a package now).
OLD_MODULES = ("train.residual", "policies.residual_agent", "policies.residual_env")


def _without_the_old_modules(monkeypatch: pytest.MonkeyPatch) -> None:
    for name in OLD_MODULES:
        monkeypatch.setitem(sys.modules, name, None)  # any import of them raises ImportError


def test_the_committed_agent_names_an_old_module_but_loads_without_it(monkeypatch):
    """SB3 pickles the learning-rate schedule, a closure of the old ``train.residual``: by value
    (cloudpickle), so loading records the old module's name but never imports it. No re-export
    shim is needed; this test fails if a future save pickles such a path by reference."""
    data = json.loads(zipfile.ZipFile(AGENT).read("data"))
    pickled = base64.b64decode(data["lr_schedule"][":serialized:"])
    assert b"train.residual" in pickled  # the premise: the committed file names the old path
    _without_the_old_modules(monkeypatch)
    from forcetrack.policies.residual.agent import ResidualANNPFTICPolicy
    from forcetrack.policies.residual.observation import observation_fields

    saved = json.loads((AGENT.parent / "residual_config.json").read_text())
    assert saved["observation_fields"] == list(observation_fields(len(saved["action"]["up"])))
    policy = ResidualANNPFTICPolicy(AGENT)
    env = gym.make("forcetrack.envs:forcetrack/TwoLinkWall-v0", wall_stiffness=5000.0)
    obs, _ = env.reset(seed=0)
    for _ in range(3500):  # into contact, where the agent acts (scope "contact")
        torque, _ = policy.predict(obs)
        obs, _, terminated, _, _ = env.step(torque)
        assert not terminated
    assert policy.trace().mode[0] == 1.0
    assert not np.array_equal(policy.gain_factors, np.ones(5))  # the agent has acted


@pytest.mark.slow
def test_the_committed_agent_still_scores_its_validation_result(monkeypatch):
    """``results/residual/validation.json`` (``train.study.sweep.validation_score``), with the old
    module paths unimportable. Within 1 %, not bit for bit: the recorded score is training's
    (SB3's EvalCallback, torch's float32 kernels, which differ between machines and versions:
    0.1 % seen), while evaluate scores with the float64 forward pass."""
    _without_the_old_modules(monkeypatch)
    from forcetrack.train.evaluate import evaluate
    from forcetrack.train.metrics import failed
    from forcetrack.train.splits import VALIDATION, VALIDATION_SEED_BASE

    recorded = json.loads((AGENT.parent / "validation.json").read_text())
    runs = evaluate([str(AGENT)], VALIDATION, seeds=1, workers=2, progress=False,
                    seed_base=VALIDATION_SEED_BASE)  # fmt: skip
    assert len(runs) == recorded["episodes"]
    assert sum(failed(r) for r in runs) == recorded["failures"]
    mean = float(np.mean([r["rms_force_error_N"] for r in runs]))
    assert mean == pytest.approx(recorded["mean_rms_force_error_N"], rel=0.01)
