"""Issue 21 item 8: ``import gymnasium`` registers the envs, with no import of the project and no
flag (``_forcetrack_gymnasium_plugin``, installed by a ``.pth`` file; ``setup.py``).

Three levels: the hook itself in fresh interpreters on this tree (installed by hand, so these run
wherever forcetrack's metadata is installed); the installation of this interpreter (the ``.pth``
really is in site-packages, a fresh ``python`` outside the repo makes the bare ids; run where
this tree is the installed one, as in CI's editable install); and the packaging (a wheel and an
editable wheel built from this tree both carry the ``.pth`` in their RECORD).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import warnings
import zipfile
from importlib.metadata import EntryPoint, PackageNotFoundError, distribution
from pathlib import Path

import gymnasium as gym
import pytest
from conftest import installed_forcetrack, installed_plugin_pth

import _forcetrack_gymnasium_plugin as plugin

ROOT = Path(__file__).resolve().parent.parent
IDS = ["TwoLinkWall-v0", "TwoLinkWallResidual-v0"]
# Modules that building an env loads: `import gymnasium` must load none of them.
HEAVY = ("numba", "envs.vector", "envs.two_link_wall", "policies.policy", "policies.residual.env")
REPORT = (
    "import sys, gymnasium as gym\n"
    "print(sorted(k for k in gym.registry if k.startswith('TwoLinkWall')))\n"
    f"print([m for m in {HEAVY!r} if m in sys.modules])\n"
)
HOOK_MODULE = b"_forcetrack_gymnasium_plugin"
HOOK = "import _forcetrack_gymnasium_plugin as p; p.install()\n"  # what the .pth line does


def python(code: str, cwd: Path, *flags: str, tree: bool = True, **env: str):
    """``code`` in a fresh interpreter in ``cwd``: on this tree (``PYTHONPATH``) or, with
    ``tree=False``, on the installation only; the opt-out variable unset unless given."""
    base = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", plugin.OPT_OUT)}
    if tree:
        base["PYTHONPATH"] = str(ROOT)
    return subprocess.run(
        [sys.executable, *flags, "-c", code],
        cwd=cwd,
        env={**base, **env},
        capture_output=True,
        text=True,
        timeout=600,
    )


def _lines(result: subprocess.CompletedProcess) -> list:
    assert result.returncode == 0, result.stderr[-3000:]
    return [eval(line) for line in result.stdout.splitlines()]


@pytest.fixture(scope="module")
def metadata() -> None:
    """The entry points are read from the installed distribution's metadata."""
    try:
        distribution(plugin.DISTRIBUTION)
    except PackageNotFoundError:
        pytest.skip("forcetrack is not installed in this interpreter (pip install -e .)")


@pytest.fixture(scope="module")
def installed() -> None:
    """This tree is this interpreter's forcetrack (CI: `pip install -e .` of the checkout)."""
    dist = installed_forcetrack()
    if dist is None:
        pytest.skip("forcetrack is not installed in this interpreter (pip install -e .)")
    direct = json.loads(dist.read_text("direct_url.json") or "{}")
    if direct.get("dir_info", {}).get("editable") and direct.get("url") != ROOT.as_uri():
        pytest.skip(f"this interpreter's forcetrack is an editable install of {direct['url']}")


# ---------------------------------------------------------------------- the hook, on this tree
def test_import_gymnasium_registers_both_ids_and_loads_no_env_module(metadata, tmp_path):
    ids, heavy = _lines(python(HOOK + REPORT, tmp_path))
    assert ids == IDS
    assert heavy == []  # registering imports string entry points only: numba waits for gym.make


def test_gymnasium_is_left_as_it_would_be_without_the_hook(metadata, tmp_path):
    code = (
        HOOK + "import importlib.util, importlib.resources, sys\n"
        "importlib.util.find_spec('gymnasium')  # finds, loads nothing: not the one shot\n"
        "import gymnasium as gym\n"
        "print('TwoLinkWall-v0' in gym.registry)\n"
        "print((type(gym.__loader__).__name__, gym.__spec__.loader is gym.__loader__))\n"
        "print(importlib.resources.files('gymnasium').joinpath('__init__.py').is_file())\n"
        "print([type(f).__name__ for f in sys.meta_path if 'Gymnasium' in type(f).__name__])\n"
    )
    registered, (loader, same), resources, finders = _lines(python(code, tmp_path))
    assert registered
    assert (loader, same) == ("SourceFileLoader", True)  # the real loader put back
    assert resources
    assert finders == []  # one shot: the finder is gone


def test_an_explicit_import_before_or_after_changes_nothing(metadata, tmp_path):
    # -W error: registering twice would warn ("Overriding environment ...").
    code = HOOK + "import envs\n" + REPORT + "import policies.residual, envs\n" + REPORT
    ids, heavy, ids_again, _ = _lines(python(code, tmp_path, "-W", "error"))
    assert ids == ids_again == IDS
    assert heavy == []


def test_the_opt_out_variable_leaves_registration_to_an_import(metadata, tmp_path):
    code = HOOK + REPORT + "import envs, policies.residual\n" + REPORT
    ids, _, ids_after_import, _ = _lines(python(code, tmp_path, **{plugin.OPT_OUT: "1"}))
    assert ids == []
    assert ids_after_import == IDS


# ------------------------------------------------------------ call_plugins, fake entry points
@pytest.fixture
def fake_plugins(tmp_path, monkeypatch):
    (tmp_path / "fake_plugins.py").write_text(
        "CALLED = []\n"
        "def boom():\n    raise RuntimeError('boom')\n"
        "def good():\n    CALLED.append('good')\n"
        "def register_in_namespace():\n"
        "    import gymnasium as gym\n"
        "    gym.register(id='Fake-v0', entry_point='fake_plugins:good')\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delenv(plugin.OPT_OUT, raising=False)
    import fake_plugins

    yield fake_plugins
    sys.modules.pop("fake_plugins", None)


def _entry(name: str, value: str) -> EntryPoint:
    return EntryPoint(name=name, value=value, group=plugin.GROUP)


def test_a_plugin_that_raises_or_is_missing_warns_and_the_next_one_runs(fake_plugins):
    entries = [
        _entry("__root__", "fake_plugins:boom"),
        _entry("__root__", "no_such_module_anywhere:register"),
        _entry("__root__", "fake_plugins:good"),
    ]
    with pytest.warns(RuntimeWarning) as caught:
        plugin.call_plugins(entries)
    messages = [str(w.message) for w in caught]
    assert "__root__ = fake_plugins:boom" in messages[0] and "RuntimeError: boom" in messages[0]
    assert "no_such_module_anywhere:register" in messages[1]
    assert fake_plugins.CALLED == ["good"]


def test_warnings_as_errors_still_never_raise(fake_plugins, capsys):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        plugin.call_plugins([_entry("__root__", "fake_plugins:boom")])
    assert "fake_plugins:boom" in capsys.readouterr().err


def test_other_names_register_in_their_namespace_as_gymnasium_0_29_did(fake_plugins):
    try:
        plugin.call_plugins([_entry("fakes", "fake_plugins:register_in_namespace")])
        assert "fakes/Fake-v0" in gym.registry and "Fake-v0" not in gym.registry
    finally:
        gym.registry.pop("fakes/Fake-v0", None)


def test_the_opt_out_calls_nothing(fake_plugins, monkeypatch):
    monkeypatch.setenv(plugin.OPT_OUT, "1")
    plugin.call_plugins([_entry("__root__", "fake_plugins:good")])
    assert fake_plugins.CALLED == []


def test_the_entry_points_called_are_this_distributions_gymnasium_envs_group(metadata):
    values = sorted(entry.value for entry in plugin._own_entry_points())
    assert values == ["envs.registration:register_envs", "policies.residual:register_envs"]


# ------------------------------------------------------------ this interpreter's installation
def test_the_installation_puts_the_pth_into_site_packages(installed):
    pth = installed_plugin_pth()
    assert pth is not None, "no forcetrack .pth in RECORD: reinstall (pip install -e .)"
    assert pth.parent == Path(sysconfig.get_paths()["purelib"])
    line = pth.read_text()
    assert line.startswith("import ") and "_forcetrack_gymnasium_plugin" in line  # site runs it
    # An editable install's modules import through setuptools' finder, installed by its own
    # .pth: site reads .pth files in name order, so ours must come after it.
    assert all(other.name < pth.name for other in pth.parent.glob("__editable__.forcetrack*.pth"))


def test_the_pth_line_is_silent_where_the_hook_module_is_gone(installed, tmp_path):
    # An editable install whose tree moved: python -S without PYTHONPATH cannot import the hook.
    line = installed_plugin_pth().read_text()
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    result = subprocess.run(
        [sys.executable, "-S", "-c", f"exec({line!r}); print('ok')"],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert result.returncode == 0 and result.stdout.startswith("ok"), result.stderr
    assert result.stderr == ""


def test_a_fresh_python_outside_the_repo_makes_and_steps_the_bare_ids(installed, tmp_path):
    code = (
        "import sys\n"
        "print([m for m in sys.modules if m.split('.')[0] in ('envs', 'policies', 'gymnasium')])\n"
        + REPORT
        + "import numpy as np\n"
        "for env_id in " + repr(IDS) + ":\n"
        "    env = gym.make(env_id)\n"
        "    env.reset(seed=0)\n"
        "    for _ in range(3):\n"
        "        obs, reward, terminated, truncated, _ = env.step(env.action_space.sample() * 0)\n"
        "    print([env_id, bool(np.isfinite(obs).all() and np.isfinite(reward)), terminated])\n"
    )
    at_start, ids, heavy, *stepped = _lines(python(code, tmp_path, tree=False))
    assert at_start == []  # the .pth imports only the hook module
    assert ids == IDS
    assert heavy == []
    assert stepped == [[env_id, True, False] for env_id in IDS]


def test_python_dash_s_reads_no_pth_so_nothing_registers(installed, tmp_path):
    purelib = sysconfig.get_paths()["purelib"]
    code = f"import sys; sys.path.append({purelib!r})\n" + REPORT
    ids, _ = _lines(python(code, tmp_path, "-S", tree=False))
    assert ids == []


# -------------------------------------------------------------------------------- packaging
def _built_wheels(tmp_path: Path) -> dict[str, zipfile.ZipFile]:
    """A wheel and an editable wheel built by the backend from a copy of this tree."""
    setuptools = pytest.importorskip("setuptools")
    if int(setuptools.__version__.split(".")[0]) < 77:
        pytest.skip(
            f"the build needs setuptools>=77 (pyproject.toml), found {setuptools.__version__}"
        )
    source = tmp_path / "src"
    ignore = shutil.ignore_patterns("__pycache__", "*.nb?", "*.egg-info")
    for name in ("envs", "policies", "train"):
        shutil.copytree(ROOT / name, source / name, ignore=ignore)
    for name in ("pyproject.toml", "setup.py", "README.md", "_forcetrack_gymnasium_plugin.py"):
        shutil.copy2(ROOT / name, source / name)
    code = (  # the names go to a file: setuptools logs to stdout
        "import json, sys; from setuptools import build_meta as b\n"
        "dist, out = sys.argv[1:]  # the backend rewrites sys.argv\n"
        "open(out, 'w').write(json.dumps([b.build_wheel(dist), b.build_editable(dist)]))"
    )
    result = subprocess.run(
        [sys.executable, "-c", code, str(tmp_path / "dist"), str(tmp_path / "names.json")],
        cwd=source,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    wheel, editable = json.loads((tmp_path / "names.json").read_text())
    return {kind: zipfile.ZipFile(tmp_path / "dist" / name) for kind, name in
            (("wheel", wheel), ("editable", editable))}  # fmt: skip


def test_both_wheels_carry_the_pth_in_their_record(tmp_path):
    # The editable wheel's .pth comes from a private setuptools hook (setup.py): this fails if a
    # setuptools release stops calling it.
    for kind, wheel in _built_wheels(tmp_path).items():
        top = [n for n in wheel.namelist() if "/" not in n]
        pths = [n for n in top if n.endswith(".pth") and HOOK_MODULE in wheel.read(n)]
        assert len(pths) == 1, (kind, top)
        record = next(n for n in wheel.namelist() if n.endswith(".dist-info/RECORD"))
        listed = [line.split(",")[0] for line in wheel.read(record).decode().splitlines()]
        assert pths[0] in listed, kind  # so pip uninstall removes it
        if kind == "wheel":
            assert "_forcetrack_gymnasium_plugin.py" in top
        else:
            assert all(n < pths[0] for n in top if n.startswith("__editable__."))
