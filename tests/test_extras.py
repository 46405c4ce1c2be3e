"""The ``zoo`` extra installs what rl-zoo's ``enjoy`` and ``record_video`` need.

An install of ``forcetrack[rl,zoo]`` holds the distributions its requirements reach. This test
computes that closure from ``pyproject.toml`` and the installed packages' metadata, then imports
what the two scripts import (``record_video``'s video writer and our renderer included) in a
subprocess where every module of a distribution outside the closure raises ``ImportError``, as it
would in such an install; optional imports (``try: import x``) then fall back as they would.
"""

from __future__ import annotations

import importlib.metadata as metadata
import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
EXTRAS = ("rl", "zoo")
# What enjoy and record_video import, at import and when they run (SB3's VecVideoRecorder imports
# moviepy when it is built; the env draws its frames with pygame).
PROBE = """
import importlib.abc, json, sys
blocked = set(json.loads(sys.argv[1]))

class Outside(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in blocked:
            raise ModuleNotFoundError(f"No module named {name!r} (not in forcetrack[rl,zoo])")
        return None

sys.meta_path.insert(0, Outside())
import rl_zoo3.enjoy, rl_zoo3.record_video
from moviepy.video.io.ImageSequenceClip import ImageSequenceClip
import pygame
import forcetrack.envs.rendering
print("ok")
"""


def _closure(requirements: list[str], extras: tuple[str, ...] = ()) -> set[str]:
    """The canonical names of the distributions ``requirements`` reach (installed metadata)."""
    from packaging.requirements import Requirement
    from packaging.utils import canonicalize_name

    found: set[str] = set()
    todo = [(r, extras) for r in requirements]
    while todo:
        text, active = todo.pop()
        requirement = Requirement(text)
        environments = [{"extra": e} for e in active] or [{"extra": ""}]
        if requirement.marker and not any(requirement.marker.evaluate(e) for e in environments):
            continue
        name = canonicalize_name(requirement.name)
        if name in found:
            continue
        found.add(name)
        try:
            requires = metadata.requires(requirement.name) or []
        except metadata.PackageNotFoundError:
            continue  # the import below then fails, naming it
        todo += [(r, tuple(requirement.extras)) for r in requires]
    return found


@pytest.mark.skipif(importlib.util.find_spec("rl_zoo3") is None, reason="rl-zoo3 not installed")
def test_the_zoo_extra_covers_what_enjoy_and_record_video_import():
    import tomllib  # Python 3.11+
    from packaging.utils import canonicalize_name

    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    wanted = list(project["dependencies"])
    for extra in EXTRAS:
        wanted += project["optional-dependencies"][extra]
    reached = _closure(wanted) | {"forcetrack"}
    blocked = sorted(
        module
        for module, dists in metadata.packages_distributions().items()
        if not {canonicalize_name(d) for d in dists} & reached
        and module not in sys.stdlib_module_names
    )
    result = subprocess.run(
        [sys.executable, "-c", PROBE, json.dumps(blocked)],
        cwd=ROOT, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.split()[-1] == "ok"


def test_the_probe_blocks_a_module_outside_the_closure():
    # The blocker itself: a distribution that is not required cannot be imported in the probe.
    code = PROBE.split("sys.meta_path.insert(0, Outside())")[0]
    code += "sys.meta_path.insert(0, Outside())\nimport json.decoder\nimport yaml\n"
    result = subprocess.run(
        [sys.executable, "-c", code, json.dumps(["yaml"])],
        cwd=ROOT, capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert result.returncode != 0 and "not in forcetrack[rl,zoo]" in result.stderr


@pytest.mark.parametrize(
    ("kwargs", "fps"),
    [({}, 50.0), ({"agent_period": 10}, 100.0), ({"render_mode": "rgb_array_list"}, 25.0)],
)
def test_the_residual_env_reports_its_exact_frame_rate(kwargs, fps):
    # One frame per agent step (what a recorder draws after each step): 50 agent steps per
    # simulated second at the default period; the drawing modes keep the plant's own 25 fps.
    import gymnasium as gym

    env_id = "forcetrack.policies.residual:forcetrack/TwoLinkWallResidual-v0"
    env = gym.make(env_id, **{"render_mode": "rgb_array", **kwargs})
    assert env.metadata["render_fps"] == fps
    period = kwargs.get("agent_period", 20)
    envs = gym.make_vec(env_id, num_envs=2, agent_period=period, render_mode="rgb_array")
    assert envs.metadata["render_fps"] == 1000.0 / period
