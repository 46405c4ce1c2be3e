"""The numba cache guard: an edit of any kernel source drops every cache of the packages."""

from __future__ import annotations

from forcetrack.envs.jit_cache import STAMP, invalidate_stale_caches, source_digest


def _project(tmp_path):
    for package in ("envs", "policies"):
        (tmp_path / package / "__pycache__").mkdir(parents=True)
        (tmp_path / package / "kernel.py").write_text("x = 1\n")
        (tmp_path / package / "__pycache__" / "kernel.step-1.py311.nbi").write_text("index")
        (tmp_path / package / "__pycache__" / "kernel.step-1.py311.1.nbc").write_text("code")
    return tmp_path


def test_caches_survive_while_sources_are_unchanged_and_go_when_one_changes(tmp_path):
    root = _project(tmp_path)
    assert invalidate_stale_caches(root)  # no stamp yet: caches of unknown origin are dropped
    assert (root / "envs" / "__pycache__" / STAMP).read_text() == source_digest(root)
    for package in ("envs", "policies"):
        (root / package / "__pycache__" / "kernel.step-1.py311.nbi").write_text("index")
    assert not invalidate_stale_caches(root)  # same sources: kept
    assert (root / "policies" / "__pycache__" / "kernel.step-1.py311.nbi").exists()
    (root / "policies" / "kernel.py").write_text("x = 2\n")  # edit one file …
    assert invalidate_stale_caches(root)
    assert not list((root / "envs" / "__pycache__").glob("*.nb?"))  # … both packages' caches go
    assert not list((root / "policies" / "__pycache__").glob("*.nb?"))


def test_the_first_compilation_is_announced_and_later_runs_are_quiet(tmp_path, capsys):
    from forcetrack.envs.jit_cache import COMPILING_MESSAGE, announce_compilation

    root = _project(tmp_path)
    invalidate_stale_caches(root)  # caches dropped: the next kernel calls compile
    assert announce_compilation(root)
    assert (
        "compiling kernels (first run only)…" in capsys.readouterr().err == COMPILING_MESSAGE + "\n"
    )
    (root / "envs" / "__pycache__" / "kernel.step-1.py311.nbi").write_text("index")
    assert not announce_compilation(root)
    assert capsys.readouterr().err == ""


def test_the_kernels_left_to_compile_are_counted_from_the_sources_and_the_cache(tmp_path):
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


def test_importing_the_packages_says_nothing_before_the_first_compilation(tmp_path):
    # Registering the envs imports forcetrack.envs and forcetrack.policies.residual: the compile
    # notice waits for the first kernel, not the first import.
    import os
    import shutil
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent
    ignore = shutil.ignore_patterns("__pycache__")
    for package in ("envs", "policies"):
        shutil.copytree(root / package, tmp_path / package, ignore=ignore)
    env = {**os.environ, "PYTHONPATH": str(tmp_path)}
    result = subprocess.run(
        [sys.executable, "-c", "import gymnasium, envs, policies.residual, envs.jit_cache as j\n"
         "print(j.caches_missing())"],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "True"  # no cache yet …
    assert result.stderr == ""  # … and still no notice


def test_the_first_kernel_entry_announces_the_compilation_once(monkeypatch, capsys):
    import numba

    from forcetrack.envs import jit_cache

    @numba.njit
    def another_fresh_kernel(x):
        return x * 2.0

    fresh = {"on": False, "checked": False, "done": 0, "total": 0}  # a process before any entry
    monkeypatch.setattr(jit_cache, "_progress", fresh)
    monkeypatch.setattr(jit_cache, "caches_missing", lambda root=None: True)
    monkeypatch.setattr(jit_cache, "kernels_to_compile", lambda root=None: 1)
    assert jit_cache.entry_point(another_fresh_kernel, 1.0)(2.0) == 4.0
    err = capsys.readouterr().err
    assert err.startswith(jit_cache.COMPILING_MESSAGE + "\n")
    assert "compiling kernel 1 of up to 1" in err and "another_fresh_kernel" in err
    jit_cache.entry_point(another_fresh_kernel, 1.0)  # compiled: no second notice
    assert capsys.readouterr().err == ""
