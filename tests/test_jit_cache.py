"""The numba cache guard: an edit of any kernel source drops every cache of the packages."""

from __future__ import annotations

from envs.jit_cache import STAMP, invalidate_stale_caches, source_digest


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
    from envs.jit_cache import COMPILING_MESSAGE, announce_compilation

    root = _project(tmp_path)
    invalidate_stale_caches(root)  # caches dropped: the next kernel calls compile
    assert announce_compilation(root)
    assert (
        "compiling kernels (first run only)…" in capsys.readouterr().err == COMPILING_MESSAGE + "\n"
    )
    (root / "envs" / "__pycache__" / "kernel.step-1.py311.nbi").write_text("index")
    assert not announce_compilation(root)
    assert capsys.readouterr().err == ""
