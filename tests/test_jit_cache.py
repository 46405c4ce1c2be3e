"""The numba cache guard: an edit of any kernel source drops every cache of the packages."""

from __future__ import annotations

import pytest

from forcetrack.envs.jit_cache import STAMP, cache_folder, invalidate_stale_caches, source_digest


@pytest.fixture
def cache_base(tmp_path, monkeypatch):
    """A cache base of this test (``NUMBA_CACHE_DIR``), so no user cache folder is touched."""
    base = tmp_path / "numba-cache"
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(base))
    return base


def _project(tmp_path):
    root = tmp_path / "project"
    for package in ("envs", "policies"):
        (root / package).mkdir(parents=True)
        (root / package / "kernel.py").write_text("x = 1\n")
        _index(root, package)
        (cache_folder(root) / package / "kernel.step-1.py311.1.nbc").write_text("code")
    return root


def _index(root, package, name="kernel.step-1.py311.nbi"):
    (cache_folder(root) / package).mkdir(parents=True, exist_ok=True)
    (cache_folder(root) / package / name).write_text("index")


def test_caches_live_in_the_cache_folder_one_per_install(cache_base, tmp_path):
    from forcetrack.envs.jit_cache import cache_path, package_root

    root = _project(tmp_path)
    assert cache_folder(root).parent == cache_base  # never beside the sources
    assert cache_folder(root) != cache_folder(tmp_path / "another")  # two checkouts: two folders
    assert cache_path(root / "policies" / "residual" / "kernel.py", root) == (
        cache_folder(root) / "policies" / "residual"
    )
    assert cache_path(tmp_path / "elsewhere.py", root) is None  # not ours: numba's locations
    assert cache_path(root / "train" / "x.py", root) is None  # train/ has no kernels
    assert cache_folder() == cache_folder(package_root())


def test_caches_survive_while_sources_are_unchanged_and_go_when_one_changes(cache_base, tmp_path):
    root = _project(tmp_path)
    (root / "envs" / "__pycache__").mkdir()
    legacy = root / "envs" / "__pycache__" / "kernel.step-1.py311.nbi"  # an older in-tree cache
    legacy.write_text("index")
    assert invalidate_stale_caches(root)  # no stamp yet: caches of unknown origin are dropped
    assert not legacy.exists()
    assert (cache_folder(root) / STAMP).read_text() == source_digest(root)
    for package in ("envs", "policies"):
        _index(root, package)
    assert not invalidate_stale_caches(root)  # same sources: kept
    assert (cache_folder(root) / "policies" / "kernel.step-1.py311.nbi").exists()
    (root / "policies" / "kernel.py").write_text("x = 2\n")  # edit one file …
    assert invalidate_stale_caches(root)
    assert not list(cache_folder(root).rglob("*.nb?"))  # … both packages' caches go


def test_the_first_compilation_is_announced_once_per_process(cache_base, tmp_path, monkeypatch):
    from forcetrack.envs import jit_cache

    root = _project(tmp_path)
    monkeypatch.setattr(jit_cache, "_progress", {"announced": False, "done": 0, "total": 0})
    assert jit_cache.announce_compilation(root)
    assert not jit_cache.announce_compilation(root)  # once per process


def test_the_kernels_left_to_compile_are_counted_from_the_sources_and_the_cache(
    cache_base, tmp_path
):
    from forcetrack.envs.jit_cache import entry_kernels, invalidate_stale_caches, kernels_to_compile

    root = _project(tmp_path)
    (root / "envs" / "user.py").write_text(
        "def entry_point(kernel, *args):  # the definition is no kernel\n    pass\n"
        "a = entry_point(step, 0)\nb = entry_point(\n    other, 1)\nc = entry_point(step, 2.0)\n"
    )
    (root / "policies" / "user.py").write_text("d = entry_point(third, 0)\n")
    assert entry_kernels(root) == {"step", "other", "third"}
    # kernel.step has its index (``_project``): two kernels are left to compile.
    assert kernels_to_compile(root) == 2
    invalidate_stale_caches(root)
    assert kernels_to_compile(root) == 3


def test_each_compiled_kernel_says_n_of_the_estimate_and_never_a_wrong_count():
    from forcetrack.envs.jit_cache import compiling_line, entry_kernels

    assert compiling_line(2, 3, "forcetrack.envs.arm.step_arm") == (
        "forcetrack: compiling kernel 2 of up to 3 (forcetrack.envs.arm.step_arm)…"
    )
    assert compiling_line(3, 3, "k") == "forcetrack: compiling kernel 3 of up to 3 (k)…"
    # Past the estimate (a kernel compiled for a second signature): n alone.
    assert compiling_line(4, 3, "k") == "forcetrack: compiling kernel 4 (k)…"
    # The project's own entry kernels are all found (one per ``entry_point`` call site).
    expected = {"step_arm", "step_rows", "step_parallel", "watch_step", "controller_step_unpacked",
                "controller_step_batch", "controller_step_parallel", "advance_row", "observe_row",
                "write_features"}  # fmt: skip
    assert entry_kernels() == expected


def _copy_packages(tmp_path):
    """envs/ and policies/ (sources only) under ``tmp_path/forcetrack``: on PYTHONPATH, the copy
    is the package a subprocess imports, with its own cache folder."""
    import shutil
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent
    for package in ("envs", "policies"):
        shutil.copytree(
            root / package, tmp_path / "forcetrack" / package,
            ignore=shutil.ignore_patterns("__pycache__"),
        )  # fmt: skip
    return tmp_path / "forcetrack"


def _python(tmp_path, code):
    import os
    import subprocess
    import sys

    env = {**os.environ, "PYTHONPATH": str(tmp_path), "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    result = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True,
        timeout=600,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    return result


def test_importing_the_packages_says_nothing_before_the_first_compilation(tmp_path):
    # Registering the envs imports forcetrack.envs and forcetrack.policies.residual: the compile
    # notice waits for the first kernel, not the first import.
    copy = _copy_packages(tmp_path)
    result = _python(
        tmp_path,
        "import gymnasium, forcetrack.envs, forcetrack.policies.residual\n"
        "import forcetrack.envs.jit_cache as j\nprint(j.caches_missing(), j.package_root())",
    )
    assert result.stdout.split() == ["True", str(copy)]  # the copy, no cache yet …
    assert result.stderr == ""  # … and still no notice


# A kernel that inlines another file's kernel: numba keys its cache on its own file only.
CALLER = """
from forcetrack.envs.jit import njit
from forcetrack.envs.probe_callee import callee


@njit(cache=True)
def caller():
    return callee() + 0.5
"""
CALLEE = (
    "from forcetrack.envs.jit import njit\n\n\n@njit(cache=True)\ndef callee():\n    return {}\n"
)


def test_caches_go_to_the_cache_folder_and_an_edit_of_an_inlined_file_recompiles(tmp_path):
    copy = _copy_packages(tmp_path)
    (copy / "envs" / "probe_caller.py").write_text(CALLER)
    (copy / "envs" / "probe_callee.py").write_text(CALLEE.format("1.0"))
    run = "from forcetrack.envs.probe_caller import caller\nprint(caller())"
    assert _python(tmp_path, run).stdout.split() == ["1.5"]
    cached = list((tmp_path / "cache").glob("forcetrack-*/envs/probe_caller.caller-*.nbi"))
    assert len(cached) == 1  # in the cache folder …
    assert not list(copy.rglob("*.nb[ic]"))  # … and nothing beside the sources
    assert _python(tmp_path, run).stdout.split() == ["1.5"]  # loaded from the cache
    (copy / "envs" / "probe_callee.py").write_text(CALLEE.format("2.0"))  # edit the inlined one
    assert _python(tmp_path, run).stdout.split() == ["2.5"]  # not the stale cached 1.5
    # The guard saw the edit in the copy's own cache folder (numba >= 0.6x also tracks it).
    (folder,) = (tmp_path / "cache").glob("forcetrack-*")
    assert (folder / STAMP).read_text() == source_digest(copy)


def test_the_first_kernel_entry_announces_the_compilation_once(monkeypatch, capsys):
    import numba

    from forcetrack.envs import jit_cache

    @numba.njit
    def another_fresh_kernel(x):
        return x * 2.0

    fresh = {"announced": False, "done": 0, "total": 0}  # a process before any compilation
    monkeypatch.setattr(jit_cache, "_progress", fresh)
    monkeypatch.setattr(jit_cache, "kernels_to_compile", lambda root=None: 1)
    assert jit_cache.entry_point(another_fresh_kernel, 1.0)(2.0) == 4.0
    err = capsys.readouterr().err
    assert err.startswith(jit_cache.COMPILING_MESSAGE + "\n")
    assert "compiling kernel 1 of up to 1" in err and "another_fresh_kernel" in err
    jit_cache.entry_point(another_fresh_kernel, 1.0)  # compiled: no second notice
    assert capsys.readouterr().err == ""


def test_every_kernel_module_takes_njit_from_the_project():
    # numba's own njit would cache beside the sources (site-packages), out of the guard's reach.
    import re
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent
    own = re.compile(r"^from numba import [^\n]*\bnjit\b|\bnumba\.njit\b|^import numba\b", re.M)
    offenders = [
        str(path.relative_to(root))
        for package in ("envs", "policies")
        for path in sorted((root / package).rglob("*.py"))
        if path.name != "jit.py" and own.search(path.read_text())
    ]
    assert offenders == []
