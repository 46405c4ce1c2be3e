"""Output folders and their records under a fresh fuzzing round (docs/output-folders.md): each
test is a reproducer of a finding (it failed before the change)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from forcetrack.train.jobs import MANIFEST_FILE, check_out_dir, unlock_out_dir
from forcetrack.train.out_folder import MAX_RECORD_BYTES


def _refused(folder: Path, *names: str) -> str:
    with pytest.raises(ValueError) as error:
        check_out_dir(folder)
    unlock_out_dir(folder)
    text = str(error.value)
    assert "\n" not in text and all(name in text for name in names), text
    return text


@pytest.mark.parametrize(
    ("entry", "message"),
    [
        ("runs\x00.json", "holds a control character"),
        ("runs\n.json", "holds a control character"),
        ("\x1b[2Jsummary.md", "holds a control character"),
        ("a" * 5000, "is a path of 5000 characters"),
    ],
)
def test_a_manifest_entry_with_control_characters_is_one_line(tmp_path, entry, message):
    # Before: a NUL gave "embedded null byte" at commit time; a newline split the error line.
    (tmp_path / MANIFEST_FILE).write_text(json.dumps({"evaluate": ["summary.md", entry]}))
    assert message in _refused(tmp_path, MANIFEST_FILE, "['evaluate'][1]")


def test_an_oversized_manifest_is_refused_before_it_is_parsed(tmp_path):
    # Before: a 22 MB manifest took 98 s to be read and checked.
    names = [f"f{k:07d}.png" for k in range(MAX_RECORD_BYTES // 14 + 1)]
    (tmp_path / MANIFEST_FILE).write_text(json.dumps({"evaluate": names}))
    assert "MiB" in _refused(tmp_path, MANIFEST_FILE, "not read")


def test_a_manifest_listing_too_many_files_is_refused(tmp_path):
    (tmp_path / MANIFEST_FILE).write_text(json.dumps({"evaluate": ["a"] * 200_000}))
    assert "lists 200000 files" in _refused(tmp_path, MANIFEST_FILE)


@pytest.mark.parametrize("name", ["x" * 101, "x" * 300])
def test_a_sweep_name_longer_than_100_characters_is_refused(name, tmp_path, capsys, monkeypatch):
    # Before: a 300-character name gave the file system's raw "File name too long".
    pytest.importorskip("ray")
    from forcetrack.train.study import sweep

    def no_work(*args, **kwargs):
        raise AssertionError("the sweep started before checking --name")

    monkeypatch.setattr(sweep, "init_ray", no_work)
    with pytest.raises(SystemExit) as exit_info:
        sweep.main(["seeds", "--name", name, "--storage", str(tmp_path / "ray")])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert "--name must be a plain name" in err and "at most 100 characters" in err, err


# ----------------------------------------------------------------- a SIGKILLed train run
TINY = [
    "--no-progress-bar", "--eval-freq", "128", "--checkpoint-freq", "128", "--hp", "n_envs=2",
    "--hp", "n_steps=64", "--hp", "batch_size=64", "--hp", "n_epochs=1",
]  # fmt: skip


def _listed(out: Path) -> set[str]:
    return set(json.loads((out / MANIFEST_FILE).read_text()).get("train", []))


def _killed_run(out: Path) -> None:
    """A tiny run SIGKILLed once it has written two checkpoints (past its first listing)."""
    import os
    import signal
    import subprocess
    import sys
    import time

    argv = [sys.executable, "-m", "forcetrack.train.rl.train_residual", "--out", str(out),
            "--timesteps", "100000", *TINY]  # fmt: skip
    env = {**os.environ, "NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
    process = subprocess.Popen(argv, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 240
        while len(list((out / "checkpoints").glob("*_steps.zip"))) < 2:
            assert process.poll() is None, process.stderr.read().decode()
            assert time.monotonic() < deadline, "the run wrote no checkpoints"
            time.sleep(0.1)
    finally:
        process.send_signal(signal.SIGKILL)
        process.wait()


def test_a_sigkilled_run_is_listed_by_the_next_run(tmp_path, capsys):
    # Before: its checkpoints, best model and evaluations sat unlisted, and the next run in the
    # folder (--overwrite or --resume) was refused for "files no job listed".
    from forcetrack.train.rl import train_residual

    out = tmp_path / "r"
    _killed_run(out)
    on_disk = {p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file()}
    assert "evaluations.npz" in on_disk and "evaluations.npz" not in _listed(out)
    (out / "checkpoints" / "notes.txt").write_text("mine")  # the user's, added after the kill
    argv = ["--out", str(out), "--overwrite", "--timesteps", "256", *TINY]
    assert train_residual.main(argv) == 0
    err = capsys.readouterr().err
    assert "files of a train run that was killed before it listed them" in err, err
    assert (out / "checkpoints" / "notes.txt").read_text() == "mine"  # not the run's: kept
    now = {p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file()}
    assert _listed(out) == {rel for rel in now if not rel.startswith(".")} - {
        "checkpoints/notes.txt"
    }
    assert not (out / ".forcetrack-train.json").exists()


def test_a_run_journal_in_a_users_folder_claims_nothing(tmp_path, capsys):
    from forcetrack.train.rl import train_residual

    out = tmp_path / "r"
    out.mkdir()
    (out / "thesis.tex").write_text("mine")
    (out / "config.json").write_text("{}")
    (out / ".forcetrack-train.json").write_text(json.dumps({"job": "train", "before": {}}))
    assert train_residual.main(["--out", str(out), "--timesteps", "256", *TINY]) == 2
    err = capsys.readouterr().err
    assert "a run journal in a folder holding files no run writes" in err, err
    assert not (out / MANIFEST_FILE).exists()


def test_a_journal_whose_manifest_is_crafted_changes_nothing(tmp_path):
    # Before: the next job completed the commit and wrote the journal's manifest as the folder's,
    # which then refused every job (a path leaving the folder in it).
    from forcetrack.train.out_folder import JOURNAL_FILE, recover

    (tmp_path / "runs.json").write_text("[]")
    (tmp_path / MANIFEST_FILE).write_text(json.dumps({"evaluate": ["runs.json"]}))
    crafted = {"evaluate": ["../elsewhere/notes.txt"]}
    journal = {"job": "evaluate", "phase": "place", "stage": ".staging-x", "aside": ".replaced-x",
               "moves": [], "files": [], "manifest": crafted}  # fmt: skip
    (tmp_path / JOURNAL_FILE).write_text(json.dumps(journal))
    with pytest.raises(ValueError, match=r"manifest: \['evaluate'\]\[0\] must be a path inside"):
        recover(tmp_path)
    assert json.loads((tmp_path / MANIFEST_FILE).read_text()) == {"evaluate": ["runs.json"]}


def test_a_journal_moving_too_many_files_is_refused_unread(tmp_path):
    # Before: a crafted 3 MB journal of 600,000 entries was checked entry by entry for minutes.
    from forcetrack.train.out_folder import JOURNAL_FILE, recover

    (tmp_path / MANIFEST_FILE).write_text("{}")
    journal = {"job": "evaluate", "phase": "place", "stage": ".staging-x", "aside": ".replaced-x",
               "moves": [], "files": ["x"] * 600_000, "manifest": {}}  # fmt: skip
    (tmp_path / JOURNAL_FILE).write_text(json.dumps(journal))
    with pytest.raises(ValueError, match="it moves more than 100000 files"):
        recover(tmp_path)
