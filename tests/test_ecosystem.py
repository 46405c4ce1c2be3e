"""Issue 21: the envs work with the tools RL users already have (Gymnasium's checkers, wrappers,
pickling, specs, vector conventions, registration, rl-zoo)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def run_python(code: str, **env: str) -> subprocess.CompletedProcess:
    """``code`` in a fresh interpreter on this tree, thread variables unset unless given."""
    base = {k: v for k, v in os.environ.items() if k not in ("OMP_WAIT_POLICY", "PYTHONPATH")}
    return subprocess.run(
        [sys.executable, "-c", code],
        cwd=ROOT,
        env={**base, "PYTHONPATH": str(ROOT), **env},
        capture_output=True,
        text=True,
        timeout=600,
    )


# ---------------------------------------------------------------------- item 2: threading
def test_import_envs_makes_numba_threads_wait_passively_even_after_torch():
    # torch first, as a training script does: numba's libgomp is its own, started later.
    result = run_python(
        "import torch, os, envs; print(os.environ['OMP_WAIT_POLICY'])\n"
        "maps = open('/proc/self/maps').read()\n"
        "import numba\n"
        "print(any('libgomp' in l and 'torch' not in l for l in maps.splitlines()))"
    )
    assert result.returncode == 0, result.stderr
    policy, numba_gomp_loaded = result.stdout.split()
    assert policy == "PASSIVE"
    assert numba_gomp_loaded == "False"  # so libgomp will read the setting when numba starts it


def test_a_wait_policy_the_user_set_wins():
    result = run_python(
        "import os, envs; print(os.environ['OMP_WAIT_POLICY'])", OMP_WAIT_POLICY="ACTIVE"
    )
    assert result.stdout.strip() == "ACTIVE", result.stderr


# ---------------------------------------------------------------------- item 8: registration
def test_import_envs_is_cheap_and_registers_without_loading_numba():
    result = run_python(
        "import sys, gymnasium as gym, envs\n"
        "print('TwoLinkWall-v0' in gym.registry, 'numba' in sys.modules)"
    )
    assert result.stdout.split() == ["True", "False"], result.stderr


def test_each_package_registers_its_own_envs_by_id_prefix():
    result = run_python(
        "import gymnasium as gym\n"
        "e = gym.make('policies.residual:TwoLinkWallResidual-v0')\n"
        "print(type(e.unwrapped).__name__, e.spec.id)\n"
        "e = gym.make('envs:TwoLinkWall-v0')\n"
        "print(type(e.unwrapped).__name__, e.spec.max_episode_steps)"
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == [
        "TwoLinkWallResidualEnv", "TwoLinkWallResidual-v0", "TwoLinkWallEnv", "10000"
    ]  # fmt: skip


def test_entry_points_are_declared_for_both_packages():
    import tomllib

    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    plugins = project["entry-points"]["gymnasium.envs"]
    assert sorted(plugins.values()) == [
        "envs.registration:register_envs", "policies.residual:register_envs"
    ]  # fmt: skip
    assert "__root__" in plugins  # bare ids, no namespace


def test_the_entry_points_register_the_ids():
    # What Gymnasium's plugin loader does with each entry point, on the declared strings.
    result = run_python(
        "import importlib, tomllib, gymnasium as gym\n"
        "eps = tomllib.load(open('pyproject.toml', 'rb'))['project']['entry-points']\n"
        "for value in eps['gymnasium.envs'].values():\n"
        "    module, function = value.split(':')\n"
        "    getattr(importlib.import_module(module), function)()\n"
        "print(sorted(k for k in gym.registry if k.startswith('TwoLinkWall')))"
    )
    assert result.stdout.strip() == "['TwoLinkWall-v0', 'TwoLinkWallResidual-v0']", result.stderr
