"""Reliability v3, A: a job writes only its own files, into a new or empty folder or over its own
previous run, and never deletes what it did not write (docs/output-folders.md). Each test is a
reproducer of the fuzzing round (it failed before the change)."""

from __future__ import annotations

import json
import os
import shlex
import stat
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from forcetrack.train import cli, evaluate, jobs, reproduce
from forcetrack.train.jobs import MANIFEST_FILE, check_out_dir, staged_output, unlock_out_dir

TINY = [
    "--no-progress-bar", "--eval-freq", "128", "--checkpoint-freq", "128", "--hp", "n_envs=2",
    "--hp", "n_steps=64", "--hp", "batch_size=64", "--hp", "n_epochs=1",
]  # fmt: skip


def _train(argv: list[str]) -> int:
    from forcetrack.train.rl import train_residual

    return train_residual.main(argv)


def _no_work(*args, **kwargs):
    raise AssertionError("the job started work before checking --out")


def _files(folder: Path) -> list[str]:
    return sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file())


def _manifest(folder: Path, **jobs_files: list[str]) -> None:
    (folder / MANIFEST_FILE).write_text(json.dumps(jobs_files))


@pytest.fixture(scope="module")
def run0(tmp_path_factory) -> Path:
    """A finished tiny run (with checkpoints and a best model), written under umask 022."""
    previous = os.umask(0o022)
    try:
        out = tmp_path_factory.mktemp("v3") / "r0"
        assert _train(["--out", str(out), "--timesteps", "256", *TINY]) == 0
    finally:
        os.umask(previous)
    return out


def _copy(run: Path, target: Path) -> Path:
    import shutil

    shutil.copytree(run, target, symlinks=True)
    return target


# ---------------------------------------------------------- 1. no manifest, no name patterns
def test_a1_a_folder_of_the_users_files_is_refused_and_left_whole(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(reproduce, "run_all", _no_work)
    out = tmp_path / "out"
    (out / "case1" / "deep").mkdir(parents=True)
    (out / "case2").mkdir()
    (out / "case1" / "mythesis.tex").write_text("t")
    (out / "case1" / "deep" / "raw.dat").write_text("d")
    (out / "case2" / "notes.txt").write_text("n")
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["reproduce", "--no-figures", "--out", str(out)])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert "holds files no forcetrack job wrote (case1/, case2/)" in err, err
    assert _files(out) == ["case1/deep/raw.dat", "case1/mythesis.tex", "case2/notes.txt"]


def test_a1_the_sweeps_gather_never_matches_the_users_folders(tmp_path):
    from forcetrack.train.study.sweep import gather_seeds

    runs = tmp_path / "runs"
    (runs / "seed_0").mkdir(parents=True)
    (runs / "seed_0" / "validation.json").write_text('{"failures": 0}')
    (runs / "seed_0" / "train_summary.json").write_text('{"timesteps": 1}')
    out = tmp_path / "study"
    for name in ("seed_notes/plan.txt", "seed_2024_photos/img.jpg", "learning_curves_mine.png"):
        (out / name).parent.mkdir(parents=True, exist_ok=True)
        (out / name).write_text("the user's")
    with pytest.raises(ValueError, match="holds files no forcetrack job wrote"):
        gather_seeds(runs, out, [0], 1)
    assert _files(out) == ["learning_curves_mine.png", "seed_2024_photos/img.jpg",
                           "seed_notes/plan.txt"]  # fmt: skip


def test_a1_an_empty_or_new_folder_is_fine_and_a_rerun_replaces_its_own(tmp_path):
    for out in (tmp_path / "new", tmp_path / "empty"):
        if out.name == "empty":
            out.mkdir()
        with staged_output(out, "evaluate") as stage:
            (stage / "runs.json").write_text("1")
            (stage / "old.png").write_text("1")
        (out / "notes.txt").write_text("the user's, beside the run's")
        with staged_output(out, "evaluate") as stage:
            (stage / "runs.json").write_text("2")
        assert _files(out) == [MANIFEST_FILE, "notes.txt", "runs.json"]  # old.png was the run's
        assert json.loads((out / MANIFEST_FILE).read_text()) == {"evaluate": ["runs.json"]}
        unlock_out_dir(out)


# --------------------------------------------------------------- 2. the user's same-named file
def test_a2_a_users_file_of_the_jobs_name_is_never_replaced(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(evaluate, "evaluate", _no_work)
    out = tmp_path / "eval"
    out.mkdir()
    (out / "summary.md").write_text("my summary")
    with pytest.raises(SystemExit):
        cli.main(["evaluate", "--suite", "tiny", "--seeds", "1", "--out", str(out)])
    assert "summary.md" in capsys.readouterr().err
    # Beside a previous run of another job, the file is refused at commit; the work is kept.
    _manifest(out, reproduce=["metrics.json"])
    (out / "summary.md").chmod(0o444)
    refused = pytest.raises(ValueError, match=r"summary\.md is not a file a forcetrack job wrote")
    with refused, staged_output(out, "evaluate") as stage:
        (stage / "summary.md").write_text("the new summary")
    assert (out / "summary.md").read_text() == "my summary"
    (kept,) = out.glob("evaluate-unsaved-*")
    assert (kept / "summary.md").read_text() == "the new summary"


# ------------------------------------------------------------------------- 3, 4. train --overwrite
def test_a3_overwrite_removes_only_the_previous_runs_files(run0, tmp_path):
    run = _copy(run0, tmp_path / "r")
    mine = ["tb/my_notes.txt", "best/keep.txt", "checkpoints/mine.zip", "monitor/x.csv", "a.txt"]
    for name in mine:
        (run / name).parent.mkdir(exist_ok=True)
        (run / name).write_text("the user's")
    previous = set(json.loads((run / MANIFEST_FILE).read_text())["train"])
    assert "checkpoints/ppo_256_steps.zip" in previous and "config.json" in previous
    assert _train(["--out", str(run), "--overwrite", "--timesteps", "128", *TINY]) == 0
    for name in mine:
        assert (run / name).read_text() == "the user's", name
    assert not (run / "checkpoints" / "ppo_256_steps.zip").exists()  # the previous run's: gone
    listed = set(json.loads((run / MANIFEST_FILE).read_text())["train"])
    assert not listed & set(mine) and "checkpoints/ppo_128_steps.zip" in listed


def test_a4_overwrite_checks_everything_before_it_deletes(run0, tmp_path, capsys):
    run = _copy(run0, tmp_path / "r")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (run / "checkpoints").rename(elsewhere / "checkpoints")
    (run / "checkpoints").symlink_to(elsewhere / "checkpoints")
    before = _files(run)
    assert _train(["--out", str(run), "--overwrite", "--timesteps", "128", *TINY]) == 2
    err = capsys.readouterr().err
    assert f"{run / 'checkpoints'} is a symbolic link" in err and "Traceback" not in err
    assert _files(run) == before and (run / "model.zip").is_file()  # nothing deleted


# ----------------------------------------------------------------------- 5. symlinked subfolders
def test_a5_writes_never_follow_a_link_out_of_the_folder(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(reproduce, "run_all", _no_work)
    out, elsewhere = tmp_path / "out", tmp_path / "elsewhere"
    out.mkdir()
    elsewhere.mkdir()
    (elsewhere / "fig02_position.png").write_text("the user's figure")
    (out / "case1").symlink_to(Path("..") / "elsewhere")
    with pytest.raises(SystemExit):
        cli.main(["reproduce", "--out", str(out)])
    assert "leads outside" in capsys.readouterr().err
    # A link made while the job ran is caught at commit, where deletion was already checked.
    (out / "case1").unlink()
    _manifest(out, reproduce=["case1/fig02_position.png"])
    (out / "case1").symlink_to(Path("..") / "elsewhere")
    with pytest.raises(ValueError, match="leads outside"), staged_output(out, "reproduce") as stage:
        (stage / "case1").mkdir()
        (stage / "case1" / "fig02_position.png").write_text("new")
    assert (elsewhere / "fig02_position.png").read_text() == "the user's figure"
    assert _files(elsewhere) == ["fig02_position.png"]


# ------------------------------------------------------------------- 6. a commit killed half way
_KILLED_COMMIT = """
import os, signal, sys
from pathlib import Path
from forcetrack.train import jobs
out = Path(sys.argv[1])
real = os.replace
def dying(src, dst):
    real(src, dst)
    if ".staging-" in str(src):  # the first new file is in place, the second is not
        os.kill(os.getpid(), signal.SIGKILL)
os.replace = dying
with jobs.staged_output(out, "evaluate") as stage:
    (stage / "runs.json").write_text("new runs")
    (stage / "summary.md").write_text("new summary")
"""


def test_a6_a_commit_killed_half_way_is_completed_by_the_next_run(tmp_path, capsys):
    out = tmp_path / "eval"
    out.mkdir()
    (out / "runs.json").write_text("old runs")
    (out / "summary.md").write_text("old summary")
    _manifest(out, evaluate=["runs.json", "summary.md"])
    done = subprocess.run([sys.executable, "-c", _KILLED_COMMIT, str(out)], timeout=120)
    assert done.returncode == -9  # SIGKILL: no finally ran
    assert any(p.name.startswith(".") and p.is_dir() for p in out.iterdir())  # half new
    check_out_dir(out)  # the next job on the folder
    unlock_out_dir(out)
    assert "completed the commit of an interrupted evaluate run" in capsys.readouterr().err
    assert (out / "runs.json").read_text() == "new runs"
    assert (out / "summary.md").read_text() == "new summary"
    assert sorted(p.name for p in out.iterdir()) == [MANIFEST_FILE, "runs.json", "summary.md"]


def test_a6_a_job_killed_before_its_commit_leaves_nothing_on_the_next_run(tmp_path, capsys):
    out = tmp_path / "eval"
    out.mkdir()
    script = (
        "import os, signal, sys\nfrom pathlib import Path\nfrom forcetrack.train import jobs\n"
        "with jobs.staged_output(Path(sys.argv[1]), 'evaluate') as stage:\n"
        "    (stage / 'runs.json').write_text('half')\n"
        "    os.kill(os.getpid(), signal.SIGKILL)\n"
    )
    subprocess.run([sys.executable, "-c", script, str(out)], timeout=120)
    assert list(out.iterdir())  # the staging folder of the killed job
    check_out_dir(out)
    unlock_out_dir(out)
    assert "removed the unfinished output of an interrupted evaluate run" in capsys.readouterr().err
    assert list(out.iterdir()) == []


# ---------------------------------------------------------------- 7. problems found at commit
@pytest.mark.parametrize(
    ("manifest", "message"),
    [
        ("[" * 100_000 + "]" * 100_000, "nested too deeply"),
        (b"\xff\xfe{}", "is not UTF-8 text"),
        (None, "is not a plain file"),  # a folder
        ('{"evaluate": "runs.json"}', r"\['evaluate'\] must be a list of files"),
        ('{"evaluate": [5]}', r"\['evaluate'\]\[0\] must be a file path"),
    ],
)
def test_a7_a_malformed_manifest_is_one_line_before_any_work(tmp_path, manifest, message):
    path = tmp_path / MANIFEST_FILE
    if manifest is None:
        path.mkdir()
    elif isinstance(manifest, bytes):
        path.write_bytes(manifest)
    else:
        path.write_text(manifest)
    with pytest.raises(ValueError, match=message) as error:
        check_out_dir(tmp_path)
    unlock_out_dir(tmp_path)
    assert MANIFEST_FILE in str(error.value) and "\n" not in str(error.value)


def test_a7_a_file_that_cannot_be_replaced_keeps_the_finished_work(tmp_path, monkeypatch):
    sub = tmp_path / "case1"
    sub.mkdir()
    (sub / "fig.png").write_text("old")
    _manifest(tmp_path, reproduce=["case1/fig.png"])
    real = os.access
    monkeypatch.setattr(jobs.os, "access", lambda p, m: Path(p) != sub and real(p, m))
    refused = pytest.raises(ValueError, match=r"case1 is not writable.*kept in")
    with refused, staged_output(tmp_path, "reproduce") as stage:
        (stage / "metrics.json").write_text("new")
    (kept,) = tmp_path.glob("reproduce-unsaved-*")
    assert _files(kept) == ["metrics.json"] and (sub / "fig.png").read_text() == "old"


# ------------------------------------------------------------------------------- 8. file modes
def test_a8_files_are_written_with_the_users_umask(run0, tmp_path):
    for name in ("model.zip", "vecnormalize.npz", "config.json", MANIFEST_FILE,
                 "checkpoints/ppo_128_steps.zip", "final_model.zip"):  # fmt: skip
        assert stat.S_IMODE((run0 / name).stat().st_mode) == 0o644, name
    previous = os.umask(0o002)
    try:
        with staged_output(tmp_path / "eval", "evaluate") as stage:
            (stage / "runs.json").write_text("[]")
    finally:
        os.umask(previous)
    assert stat.S_IMODE((tmp_path / "eval" / MANIFEST_FILE).stat().st_mode) == 0o664


# ------------------------------------------------------------------- 9, 10. resume guard, hint
def test_a9_a_run_folder_without_its_run_block_is_refused_on_resume(run0, tmp_path, capsys):
    run = _copy(run0, tmp_path / "r")
    (run / "config.json").write_text("{}")
    checkpoint = run / "checkpoints" / "ppo_128_steps.zip"
    argv = ["--out", str(run), "--resume", str(checkpoint), "--timesteps", "384", *TINY,
            "--hp", "gamma=0.5", "--seed", "7"]  # fmt: skip
    assert _train(argv) == 2
    assert "has no positive run.timesteps" in capsys.readouterr().err
    (run / "config.json").write_text('{"run": {"timesteps": 256}}')
    assert _train(argv) == 2
    assert "has no 'hyperparameters' block" in capsys.readouterr().err


def _trained(out: Path) -> int:
    return json.loads((out / "train_summary.json").read_text())["timesteps"]


def test_a10_the_interrupt_hint_continues_that_run(tmp_path, monkeypatch, capsys):
    from stable_baselines3.common.callbacks import BaseCallback

    from forcetrack.train.rl import train_residual

    class Interrupt(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps >= 130:
                raise KeyboardInterrupt
            return True

    original = train_residual._make_callbacks
    patched = lambda *a, **k: [*original(*a, **k), Interrupt()]  # noqa: E731
    monkeypatch.setattr(train_residual, "_make_callbacks", patched)
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "r"
    assert _train(["--out", str(out), "--timesteps", "512", *TINY]) == 130
    hint = capsys.readouterr().out.strip().splitlines()[-1]
    words = shlex.split(hint)
    assert words[words.index("--out") + 1] == str(out)
    assert words[words.index("--timesteps") + 1] == "512"
    monkeypatch.setattr(train_residual, "_make_callbacks", original)
    checkpoint = Path(words[words.index("--resume") + 1])
    first = next(k for k, word in enumerate(words) if word.startswith("--"))
    assert _train(words[first:]) == 0  # exactly what it printed, as a new user would
    assert 512 <= _trained(out) < 512 + 128  # whole rollouts
    # Only --resume CHECKPOINT (and the run's options): that run, its folder, its 512 steps.
    (out / "train_summary.json").unlink()
    assert _train(["--resume", str(checkpoint), *TINY]) == 0
    assert 512 <= _trained(out) < 512 + 128  # whole rollouts
    assert not (tmp_path / "runs").exists()  # never the default folder
    assert _train(["--out", str(tmp_path / "other"), "--resume", str(checkpoint), *TINY]) == 2
    assert f"is a checkpoint of the run in {out}" in capsys.readouterr().err


# ------------------------------------------------------------------------------- 11. sweep
@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["seeds", "--name", "../../escape"], "--name must be a plain name"),
        (["seeds", "--name", "/abs"], "--name must be a plain name"),
        (["baseline", "--seeds", "3"], "--seeds is an option of `sweep seeds`"),
        (["seeds", "--trials", "5"], "--trials is an option of `sweep baseline`"),
        (["baseline", "--hp", "gamma=0.9"], "--hp is an option of `sweep seeds`"),
    ],
)
def test_a11_sweep_options_that_do_not_apply_are_refused(argv, message, tmp_path, capsys,
                                                         monkeypatch):  # fmt: skip
    pytest.importorskip("ray")
    from forcetrack.train.study import sweep

    monkeypatch.setattr(sweep, "init_ray", _no_work)
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exit_info:
        sweep.main([*argv, "--storage", str(tmp_path / "ray")])
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "escape").exists()


def test_a2_a_single_file_output_never_replaces_a_users_file(tmp_path, capsys):
    """``sweep baseline --out FILE`` / ``tune_baseline --out FILE`` replace only a tuned-gains
    result they wrote, never another file of that name (nor one behind a symbolic link)."""
    import shutil

    from forcetrack.train.jobs import check_out_file
    from forcetrack.train.study import tune_baseline

    mine = tmp_path / "notes.json"
    mine.write_text('{"my": "notes"}\n')
    with pytest.raises(SystemExit) as stop:
        tune_baseline.main(["--trials", "1", "--out", str(mine)])
    assert stop.value.code == 2
    assert "is not a result of this job" in capsys.readouterr().err
    assert mine.read_text() == '{"my": "notes"}\n'
    tuned = tmp_path / "tuned.json"
    shutil.copyfile(Path(__file__).resolve().parents[1] / "results" / "annpftic_tuned.json", tuned)
    assert check_out_file(tuned, ours=tune_baseline.is_tuned_gains_file) == tuned  # its own
    link = tmp_path / "link.json"
    link.symlink_to(tuned)
    with pytest.raises(ValueError, match="not a result of this job"):
        check_out_file(link, ours=tune_baseline.is_tuned_gains_file)
    assert check_out_file(tmp_path / "new.json") == tmp_path / "new.json"


class _InProcessPool:
    """A stand-in for the process pool: study v2's select validates candidates in-process."""

    def __init__(self, *args, **kwargs):
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def map(self, function, items):
        return [function(item) for item in items]


def _fake_seed_runs(root: Path, seeds) -> Path:
    for k in seeds:
        folder = root / f"seed_{k}"
        folder.mkdir(parents=True)
        for name in ("train_summary.json", "model.zip", "vecnormalize.npz", "command.txt"):
            (folder / name).write_text(f"{name} of seed {k}\n")
    return root


def test_a_study_v2_select_stages_its_files_and_carries_earlier_seeds(tmp_path, monkeypatch):
    """select writes only its own files, all at once, into a folder it owns; seeds chosen by
    an earlier select stay; a folder holding a user's files is refused untouched."""
    import concurrent.futures

    from forcetrack.train.study import v2

    def fake_select_seed(folder: Path) -> dict:
        k = int(folder.name.split("_")[1])
        score = {"failures": 0, "mean_rms_force_error_N": 1.0 + k}
        files = {
            "model": str(folder / "model.zip"),
            "vecnormalize": str(folder / "vecnormalize.npz"),
        }
        return {**files, "chosen": "final", "validation": score}

    monkeypatch.setattr(concurrent.futures, "ProcessPoolExecutor", _InProcessPool)
    monkeypatch.setattr(v2, "select_seed", fake_select_seed)
    monkeypatch.setattr(v2, "convert_own_pickles", lambda folder: None)
    monkeypatch.setattr(v2, "classical_validation", dict)
    runs = _fake_seed_runs(tmp_path / "runs", (0, 1))
    taken = tmp_path / "taken"
    taken.mkdir()
    (taken / "notes.txt").write_text("mine\n")
    with pytest.raises(ValueError):
        v2.select(runs, taken, None, seeds=[0])
    assert sorted(p.name for p in taken.iterdir()) == ["notes.txt"]
    out, release = tmp_path / "out", tmp_path / "release"
    v2.select(runs, out, release, seeds=[1])
    payload = v2.select(runs, out, release, seeds=[0])
    assert sorted(payload["seeds"]) == ["seed_0", "seed_1"] and payload["released"] == "seed_0"
    assert (out / "seeds" / "seed_1" / "model.zip").read_text() == "model.zip of seed 1\n"
    assert (release / "model.zip").read_text() == "model.zip of seed 0\n"
    listed = json.loads((out / MANIFEST_FILE).read_text())["study_v2_select"]
    assert "selection.json" in listed and "seeds/seed_1/validation.json" in listed
    user_release = tmp_path / "user_release"
    user_release.mkdir()
    (user_release / "model.zip").write_text("the user's model\n")
    with pytest.raises(ValueError):
        v2.select(runs, out, user_release, seeds=[0])
    assert (user_release / "model.zip").read_text() == "the user's model\n"


def _journal(folder: Path, moves: list, files: list, phase: str = "aside") -> None:
    journal = {"job": "evaluate", "stage": ".staging-x", "aside": ".replaced-x", "moves": moves,
               "files": files, "manifest": {}, "phase": phase}  # fmt: skip
    (folder / ".forcetrack-commit.json").write_text(json.dumps(journal))


def test_a6_a_crafted_journal_in_a_users_folder_deletes_nothing(tmp_path):
    """A journal in a folder no job owns is not recovered: the folder is refused untouched."""
    folder = tmp_path / "j1"
    folder.mkdir()
    (folder / "mythesis.tex").write_text("thesis\n")
    _journal(folder, [["0", "mythesis.tex"]], [])
    with pytest.raises(ValueError, match="holds files no forcetrack job wrote"):
        check_out_dir(folder)
    unlock_out_dir(folder)
    assert (folder / "mythesis.tex").read_text() == "thesis\n"


def test_a6_a_journal_may_move_only_listed_files_and_place_only_inside(tmp_path):
    owned = tmp_path / "j2"
    owned.mkdir()
    (owned / MANIFEST_FILE).write_text('{"evaluate": ["runs.json"]}\n')
    (owned / "runs.json").write_text("[]\n")
    (owned / "mythesis.tex").write_text("thesis\n")
    _journal(owned, [["0", "mythesis.tex"]], [])
    with pytest.raises(ValueError, match="moves files no job listed"):
        check_out_dir(owned)
    unlock_out_dir(owned)
    assert (owned / "mythesis.tex").read_text() == "thesis\n"
    outside = tmp_path / "outside"
    outside.mkdir()
    (owned / "case1").symlink_to(outside)
    (owned / ".staging-x" / "case1").mkdir(parents=True)
    (owned / ".staging-x" / "case1" / "evil.txt").write_text("payload\n")
    _journal(owned, [], ["case1/evil.txt"], phase="place")
    with pytest.raises(ValueError, match="places files outside the folder"):
        check_out_dir(owned)
    unlock_out_dir(owned)
    assert list(outside.iterdir()) == []


def test_a6_train_completes_an_interrupted_commit_before_it_writes(tmp_path, monkeypatch, capsys):
    from forcetrack.train.rl import train_residual

    def stop(run, schedule):
        raise ValueError("stop here")

    called = []
    monkeypatch.setattr(train_residual, "recover", lambda out: called.append(Path(out)))
    monkeypatch.setattr(train_residual, "check_output", stop)
    with pytest.raises(ValueError, match="stop here"):
        train_residual.train(train_residual.RunConfig(out=str(tmp_path / "t")), "cmd")
    unlock_out_dir(tmp_path / "t")
    assert called == [tmp_path / "t"]  # after the lock, before anything is checked or written


def test_a6_study_v2_refuses_a_release_inside_the_runs_or_the_out_folder(tmp_path):
    from forcetrack.train.study import v2

    runs = _fake_seed_runs(tmp_path / "runs", (0,))
    with pytest.raises(ValueError, match="inside --runs"):
        v2.select(runs, tmp_path / "out", runs / "seed_0")
    with pytest.raises(ValueError, match="must be separate folders"):
        v2.select(runs, tmp_path / "same", tmp_path / "same")
    assert (runs / "seed_0" / "model.zip").read_text() == "model.zip of seed 0\n"


def test_a3_a_fresh_run_refuses_user_files_in_its_folders(tmp_path, capsys):
    """A user's file named like a checkpoint inside checkpoints/ is never replaced: a fresh run
    refuses the folder before it writes (the run's folders are checked file by file)."""
    out = tmp_path / "t1"
    (out / "checkpoints").mkdir(parents=True)
    (out / MANIFEST_FILE).write_text("{}\n")
    (out / "checkpoints" / "ppo_128_steps.zip").write_text("mine\n")
    assert _train(["--out", str(out), "--timesteps", "256", *TINY]) == 2
    assert "checkpoints/ppo_128_steps.zip" in capsys.readouterr().err
    assert (out / "checkpoints" / "ppo_128_steps.zip").read_text() == "mine\n"
    assert _files(out) == [MANIFEST_FILE, "checkpoints/ppo_128_steps.zip"]


def test_a3_a_run_claims_only_its_own_names():
    """record_run lists what the run wrote by the run's names: a user's notes edited or added
    in the folder while it trained stay the user's (and --overwrite then leaves them)."""
    from forcetrack.train.rl.run_folder import a_run_path, would_write

    assert a_run_path("model.zip") and a_run_path("checkpoints/ppo_128_steps.zip")
    assert a_run_path("monitor/part0/train.monitor.csv")
    assert a_run_path("tb/ppo_1/events.out.tfevents.1703370000.host.42.0")
    # the user's files in the run's folders are not claimed (--overwrite would remove them)
    assert not a_run_path("checkpoints/notes.txt") and not a_run_path("tb/ppo_1/notes.txt")
    assert not a_run_path("best/mine.zip") and not a_run_path("monitor/part0/plot.png")
    assert not a_run_path("notes.txt") and not a_run_path("plan.md")
    assert not a_run_path("checkpoints") and not a_run_path("mine/model.zip")
    # where a fresh run would write a file of that name (a user's file there is refused)
    assert would_write("checkpoints/ppo_128_steps.zip", "ppo") and would_write(
        "best/best_model.zip", "ppo"
    )
    assert not would_write("checkpoints/mine.zip", "ppo") and not would_write(
        "tb/my_notes.txt", "ppo"
    )


@pytest.mark.parametrize(
    ("action", "message"),
    [
        (np.array(["1", "2"]), "<U1 values, not a torque"),
        (np.array([True, False]), "bool values, not a torque"),
        ([[1.0], [1.0, 2.0]], "list, not a torque"),
        (np.array([1 + 1j, 2.0]), "complex torque"),
    ],
)
def test_b_a_plug_ins_string_bool_ragged_or_complex_torque_is_refused(action, message):
    from forcetrack.train.rollout import BadActionError, checked_action

    with pytest.raises(BadActionError, match=message):
        checked_action(action, (2,))
    assert checked_action(np.array([1, 2]), (2,)).dtype == np.float64  # integers are numbers


def test_a_overwrite_and_resume_together_are_refused():
    from forcetrack.train.rl.config import RunConfig

    with pytest.raises(ValueError, match="--overwrite and --resume exclude each other"):
        RunConfig(overwrite=True, resume="runs/r/checkpoints/ppo_128_steps.zip")
