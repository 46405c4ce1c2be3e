"""A regular (non-editable) install works: the wheel holds everything the jobs read, and from an
empty folder ``forcetrack evaluate`` and ``forcetrack train`` run on it.

The wheel is built from the tracked files only (a copy of the tree), installed with ``--no-deps``
into a fresh venv whose site-packages reach this interpreter's dependencies through a ``.pth``
line (a plain path line: the editable install's own ``.pth`` hook in there is not run), so the
installed ``forcetrack`` is the wheel's and nothing else of this checkout.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

from forcetrack.train.locations import RELEASED_FILES

ROOT = Path(__file__).resolve().parent.parent
TIMEOUT = 1200  # s: a fresh install compiles every kernel it runs once (~1-3 min on 2 busy cores)


def _tracked_copy(target: Path) -> Path:
    """The tracked files of the checkout (as a clone would have them) copied into ``target``."""
    listed = subprocess.run(
        ["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
        cwd=ROOT, capture_output=True, check=True, timeout=60,
    ).stdout.split(b"\0")  # fmt: skip
    for name in filter(None, listed):
        source = ROOT / name.decode()
        if source.is_file():
            (target / name.decode()).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, target / name.decode())
    return target


def _run(command: list[str], cwd: Path, env: dict[str, str]) -> subprocess.CompletedProcess:
    result = subprocess.run(
        command, cwd=cwd, env=env, capture_output=True, text=True, timeout=TIMEOUT
    )
    assert result.returncode == 0, f"{command}\n{result.stdout[-3000:]}\n{result.stderr[-3000:]}"
    return result


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("needs the git checkout (the wheel is built from its tracked files)")
    work = tmp_path_factory.mktemp("wheel")
    source = _tracked_copy(work / "source")
    env = {**os.environ, "PIP_NO_INDEX": "1", "PIP_DISABLE_PIP_VERSION_CHECK": "1"}
    _run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
         "--wheel-dir", str(work / "dist"), str(source)],
        work, env,
    )  # fmt: skip
    (built,) = (work / "dist").glob("forcetrack-*.whl")
    return built


def test_the_wheel_ships_the_released_files_and_the_hyperparameters(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    for name in RELEASED_FILES:
        assert f"forcetrack/results/{name}" in names
        # The shipped file is the committed one, byte for byte.
        with zipfile.ZipFile(wheel).open(f"forcetrack/results/{name}") as shipped:
            assert shipped.read() == (ROOT / "results" / name).read_bytes()
    assert "forcetrack/hyperparams/ppo.yml" in names
    # Nothing else of results/ (the evaluations, the studies' runs) and no numba cache.
    data = {n for n in names if n.startswith("forcetrack/results/")}
    assert data == {f"forcetrack/results/{name}" for name in RELEASED_FILES}
    assert not [n for n in names if n.endswith((".nbi", ".nbc"))]
    assert not [n for n in names if n.split("/")[0] in ("envs", "policies", "train", "results")]


def test_package_data_lists_exactly_the_released_files():
    import tomllib  # Python 3.11+

    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = {
        "/".join([*package.split(".")[2:], name])
        for package, names in config["package-data"].items()
        if package.startswith("forcetrack.results")
        for name in names
    }
    assert listed == set(RELEASED_FILES)


@pytest.fixture(scope="module")
def installed(wheel, tmp_path_factory) -> tuple[Path, dict[str, str]]:
    venv = tmp_path_factory.mktemp("venv") / "venv"
    env = {**os.environ, "PIP_NO_INDEX": "1", "PIP_DISABLE_PIP_VERSION_CHECK": "1"}
    for variable in ("PYTHONPATH", "NUMBA_CACHE_DIR", "VIRTUAL_ENV"):
        env.pop(variable, None)
    _run([sys.executable, "-m", "venv", "--without-pip", str(venv)], venv.parent, env)
    python = venv / "bin" / "python"
    _run(
        [sys.executable, "-m", "pip", "--python", str(python), "install", "--no-deps", str(wheel)],
        venv.parent, env,
    )  # fmt: skip
    site = Path(
        _run([str(python), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
             venv.parent, env).stdout.strip()
    )  # fmt: skip
    # The dependencies: this interpreter's site-packages, after the venv's own.
    (site / "zz_forcetrack_test_deps.pth").write_text(sysconfig.get_path("purelib") + "\n")
    env.update(OMP_NUM_THREADS="1", NUMBA_NUM_THREADS="1", OMP_WAIT_POLICY="PASSIVE")
    env["PATH"] = f"{venv / 'bin'}{os.pathsep}{env.get('PATH', '')}"
    # The numba caches a fresh install writes go to a folder of this test.
    env["XDG_CACHE_HOME"] = str(venv.parent / "cache")
    return venv, env


@pytest.mark.slow
def test_from_an_empty_folder_the_wheel_evaluates_and_trains(installed, tmp_path):
    venv, env = installed
    here = tmp_path / "empty"
    here.mkdir()
    probe = _run(
        [str(venv / "bin" / "python"), "-c",
         "import forcetrack.train, forcetrack.envs; print(forcetrack.train.__file__)"],
        here, env,
    )  # fmt: skip
    assert Path(probe.stdout.strip()).is_relative_to(venv)  # the wheel's package, not the tree's

    forcetrack = str(venv / "bin" / "forcetrack")
    evaluate = _run(
        [forcetrack, "evaluate", "--suite", "tiny", "--seeds", "1", "--no-plots",
         "--policy", "annpftic", "annpftic-tuned"],
        here, env,
    )  # fmt: skip
    assert (here / "runs" / "eval" / "summary.md").is_file(), evaluate.stdout
    assert "annpftic-tuned" in (here / "runs" / "eval" / "summary.md").read_text()

    _run(
        [forcetrack, "train", "--timesteps", "128", "--out", "runs/smoke", "--no-progress-bar",
         "--eval-freq", "128", "--checkpoint-freq", "128", "--hp", "n_envs=4",
         "--hp", "n_steps=32", "--hp", "batch_size=64"],
        here, env,
    )  # fmt: skip
    run = here / "runs" / "smoke"
    assert all((run / name).is_file() for name in ("model.zip", "residual_config.json"))
    # The default base is annpftic-tuned, read from the wheel's package data; no git checkout.
    assert "# git: no checkout (installed forcetrack 0.1.0)" in (run / "command.txt").read_text()
    # The jobs wrote only into the folder they ran in, and the kernels' caches into the user
    # cache folder: an uninstall leaves nothing of forcetrack in site-packages.
    assert sorted(p.name for p in here.iterdir()) == ["runs"]
    assert list((Path(env["XDG_CACHE_HOME"]) / "forcetrack" / "numba").rglob("*.nbi"))
    site = Path(probe.stdout.strip()).parents[1]
    _run(
        [sys.executable, "-m", "pip", "--python", str(venv / "bin" / "python"), "uninstall",
         "--yes", "forcetrack"],
        here, env,
    )  # fmt: skip
    assert not (site / "forcetrack").exists(), sorted((site / "forcetrack").rglob("*"))[:10]
