"""The outer-loop plug-in point: ``policies.outer_loop``'s dispatchers come from ``OUTER_LOOPS``.

Adding a loop is its module plus its entry in ``OUTER_LOOPS``: the dispatchers name no loop, each
registered kind reaches exactly its own module's phases (bit-identical to calling them), and a
new module registered in a copy of the package drives the controller kernel unchanged.
"""

from __future__ import annotations

import inspect
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from numba import njit

from forcetrack.policies import ControllerConfig
from forcetrack.policies import outer_loop as ol
from forcetrack.policies.model import build_model

ROOT = Path(__file__).resolve().parent.parent
DISPATCHERS = (ol.engage_outer, ol.outer_command, ol.advance_outer)
# F_d*, Ḟ_d*, F_e per period: a force that rises, overshoots and settles (arbitrary but varied).
STEPS = 50
_t = np.arange(STEPS) * 1e-3
INPUTS = np.stack([50.0 + 5.0 * np.sin(40.0 * _t), 200.0 * np.cos(40.0 * _t), 45.0 + _t], axis=1)


@njit
def _drive(engage, command, advance, config, state, inputs):
    """Engage, then command and advance over ``inputs``; the commands (n, 3) row by row."""
    cfg, st = config[0], state[0]
    st.wall_k, st.wall_b, st.wall_x = cfg.ke, cfg.be, cfg.xe  # as the controller engages
    engage(cfg, st, inputs[0, 0], inputs[0, 1], 0.8, 0.01)
    out = np.empty((inputs.shape[0], 3))
    for k in range(inputs.shape[0]):
        force, dforce, measured = inputs[k, 0], inputs[k, 1], inputs[k, 2]
        out[k, 0], out[k, 1], out[k, 2] = command(cfg, st, force, dforce, measured)
        advance(cfg, st, force, dforce, measured)
    return out


def test_the_dispatchers_name_no_outer_loop():
    names = [o.module.__name__.rsplit(".", 1)[-1] for o in ol.OUTER_LOOPS]
    names += [o.module.NAME for o in ol.OUTER_LOOPS] + [o.gains.__name__ for o in ol.OUTER_LOOPS]
    for dispatcher in DISPATCHERS:
        source = inspect.getsource(dispatcher.py_func)
        assert "literal_unroll" in source
        assert not [name for name in names if name in source], dispatcher.__name__


@pytest.mark.parametrize("kind", range(len(ol.OUTER_LOOPS)))
def test_every_registered_kind_reaches_its_own_phases_bit_identically(kind):
    loop = ol.OUTER_LOOPS[kind]
    model = build_model(ControllerConfig(outer=loop.gains()))
    assert model.config[0]["outer_kind"] == kind == ol.outer_kind(loop.gains())
    via_dispatch, direct = model.initial_state.copy(), model.initial_state.copy()
    commands = _drive(*DISPATCHERS, model.config, via_dispatch, INPUTS)
    m = loop.module
    expected = _drive(m.engage, m.command, m.advance, model.config, direct, INPUTS)
    assert np.isfinite(commands).all() and np.ptp(commands[:, 0]) > 0.0
    assert commands.tobytes() == expected.tobytes()
    assert _fields(via_dispatch) == _fields(direct)
    assert _fields(via_dispatch["outer"][m.NAME]) != _fields(model.initial_state["outer"][m.NAME])


def _fields(record: np.ndarray) -> dict[str, bytes]:
    """Every leaf field's bytes by dotted name (aligned records' padding is not data)."""
    if record.dtype.names is None:
        return {"": record.tobytes()}
    return {
        f"{name}.{leaf}": value
        for name in record.dtype.names
        for leaf, value in _fields(record[name]).items()
    }


PROBE = '''
"""A test-only outer loop: X_c = x_0 + offset; counts its advances."""

from dataclasses import dataclass

import numpy as np
from numba import njit

from forcetrack.policies.outer_gains import OuterGains

NAME = "probe"
GAINS = np.dtype([("offset", "f8")])
STATE = np.dtype([("x0", "f8"), ("advances", "f8")])


@dataclass(frozen=True)
class ProbeGains(OuterGains):
    offset: float = 0.0


def pack(gains, record):
    record["offset"] = gains.offset


@njit(cache=True, error_model="numpy")
def engage(cfg, st, force, dforce, xc, dxc):
    st.outer.probe.x0 = xc


@njit(cache=True, error_model="numpy")
def command(cfg, st, force, dforce, measured):
    return st.outer.probe.x0 + cfg.outer.probe.offset, 0.0, 0.0


@njit(cache=True, error_model="numpy")
def advance(cfg, st, force, dforce, measured):
    st.outer.probe.advances += 1.0
'''

# In the copy: a path held 0.1 m short of the wall (arms contact), then on the wall with 50 N
# measured until the controller engages and stays in contact.
DRIVE = """
import numpy as np
from forcetrack.envs.observation import FORCE, TIME, X_DES
from forcetrack.policies import ControllerConfig, ImpedancePolicy
from forcetrack.policies.outer_probe import ProbeGains

policy = ImpedancePolicy(ControllerConfig(outer=ProbeGains(offset=0.0125)))
wall = policy.config.environment.position
obs = np.zeros(19)
obs[0], obs[1] = 0.5, 1.0
contact = 0
for k in range(400):
    obs[TIME] = k * policy.config.dt
    obs[X_DES.start] = wall - (0.1 if k < 10 else 0.0)
    obs[FORCE.start] = 0.0 if k < 10 else 50.0
    policy.predict(obs)
    st = policy.data.state[0]
    if st["mode"] == 1:
        if contact == 0:
            x0 = st["outer"]["probe"]["x0"]
        contact += 1
        assert st["xc"][0] == x0 + 0.0125
assert contact > 100 and st["outer"]["probe"]["advances"] == contact, contact
print("probe dispatched", contact)
"""


def _write_if_changed(path: Path, text: str) -> None:
    # An unchanged file keeps its mtime, so numba's caches in the copy stay valid across runs.
    if not path.exists() or path.read_text() != text:
        path.write_text(text)


def _package_with_probe(root: Path) -> None:
    """envs/ and policies/ copied under ``root/forcetrack`` (the namespace the packages install
    into: ``root`` on PYTHONPATH comes before the installed ones), the probe module added and
    registered."""
    for package in ("envs", "policies"):
        # copy2 keeps the mtimes, so an unchanged source keeps the copy's caches.
        shutil.copytree(
            ROOT / package, root / "forcetrack" / package, dirs_exist_ok=True,
            ignore=shutil.ignore_patterns("__py*", "outer_loop.py"),
        )  # fmt: skip
    policies = root / "forcetrack" / "policies"
    _write_if_changed(policies / "outer_probe.py", PROBE)
    source = (ROOT / "policies" / "outer_loop.py").read_text()
    imports = "from forcetrack.policies import outer_admittance, outer_aftic, outer_pid\n"
    entry = "    OuterLoop(AdmittanceGains, outer_admittance),\n"
    assert source.count(imports) == source.count(entry) == 1
    source = source.replace(imports, imports[:-1] + ", outer_probe\n")
    source = source.replace(entry, entry + "    OuterLoop(outer_probe.ProbeGains, outer_probe),\n")
    _write_if_changed(policies / "outer_loop.py", source)


@pytest.mark.slow
def test_a_new_loop_is_its_module_plus_its_registry_entry(request, tmp_path):
    # The kernels compile in the copy (~30 s); pytest's cache keeps them for the next run.
    cache = getattr(request.config, "cache", None)
    root = cache.mkdir("outer-loop-probe") if cache is not None else tmp_path
    _package_with_probe(root)
    # The copy's caches stay with the copy (kept for the next run; jit_cache sees edits).
    env = {**os.environ, "PYTHONPATH": str(root), "NUMBA_CACHE_DIR": str(root / "numba-cache")}
    result = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(DRIVE)],
        cwd=root, env=env, capture_output=True, text=True, timeout=600, check=False,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    assert "probe dispatched" in result.stdout
