"""Issue 12, jobs: outputs checked before work and written atomically, defaults outside results/,
argparse-style errors, both repeated ``--policy`` options evaluated, huge runs refused.

Each test is a reproducer of the issue (it failed before the fix).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from forcetrack.train import cli, evaluate, reproduce
from forcetrack.train.jobs import MANIFEST_FILE, RUNS, staged_output
from forcetrack.train.scenarios import get_suite


def _no_work(*args, **kwargs):
    raise AssertionError("the job started work before checking --out")


@pytest.mark.parametrize("job", ["evaluate", "reproduce"])
def test_a_file_as_out_is_refused_before_any_work(job, tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(evaluate, "evaluate", _no_work)
    monkeypatch.setattr(reproduce, "run_all", _no_work)
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    for out in (blocker, blocker / "below"):
        with pytest.raises(SystemExit) as exit_info:
            cli.main([job, "--out", str(out)])
        assert exit_info.value.code == 2
        err = capsys.readouterr().err
        assert f"forcetrack {job}: error: --out:" in err and "Traceback" not in err


def _previous_run(folder: Path, job: str, *names: str) -> None:
    """``folder`` as a previous run of ``job`` left it: its files and its manifest."""
    (folder / MANIFEST_FILE).write_text(json.dumps({job: list(names)}))


def test_a_folder_where_a_file_goes_leaves_the_old_results_whole(tmp_path):
    (tmp_path / "summary.md").write_text("old")
    _previous_run(tmp_path, "job", "summary.md")
    (tmp_path / "runs.json").mkdir()  # the new runs.json cannot replace a folder
    with pytest.raises(ValueError, match=r"runs\.json.*kept in"), staged_output(tmp_path) as stage:
        (stage / "summary.md").write_text("new")
        (stage / "runs.json").write_text("new")
    assert (tmp_path / "summary.md").read_text() == "old"
    kept = [p for p in tmp_path.iterdir() if p.name.startswith("job-unsaved-")]
    assert len(kept) == 1 and (kept[0] / "summary.md").read_text() == "new"  # the work survives
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        [MANIFEST_FILE, kept[0].name, "runs.json", "summary.md"]
    )


def test_a_job_that_fails_while_writing_changes_nothing(tmp_path):
    (tmp_path / "metrics.json").write_text("old")
    _previous_run(tmp_path, "job", "metrics.json")
    with pytest.raises(RuntimeError), staged_output(tmp_path) as stage:
        (stage / "metrics.json").write_text("new")
        raise RuntimeError("a figure failed")
    assert (tmp_path / "metrics.json").read_text() == "old"
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == [MANIFEST_FILE, "metrics.json"]  # no staging left behind


def test_default_outputs_are_in_the_ignored_runs_folder():
    parser = cli.build_parser()
    assert parser.parse_args(["evaluate"]).out == RUNS / "eval"
    assert parser.parse_args(["reproduce"]).out == RUNS / "reproduce"
    ignored = (Path(__file__).parent.parent / ".gitignore").read_text().split()
    assert f"{RUNS}/" in ignored


def test_repeated_policy_options_are_all_evaluated(tmp_path, capsys):
    out = tmp_path / "eval"
    args = ["evaluate", "--policy", "annpftic", "--policy", "aftic", "--suite", "tiny"]
    assert cli.main([*args, "--seeds", "1", "--out", str(out), "--no-plots"]) == 0
    runs = json.loads((out / "runs.json").read_text())
    assert sorted({r["policy"] for r in runs}) == ["aftic", "annpftic"]
    assert cli.build_parser().parse_args(["evaluate"]).policy is None  # → the two defaults


def test_a_run_too_large_for_memory_is_refused_at_once():
    with pytest.raises(ValueError, match="memory"):
        evaluate.evaluate(["annpftic"], get_suite("tiny"), seeds=100_000_000, progress=False)


@pytest.mark.parametrize(
    "argv",
    [
        ["evaluate", "--workers", "0"],
        ["evaluate", "--seeds", "0"],
        ["evaluate", "--out", ""],
        ["reproduce", "--out", ""],
        ["evaluate", "--policy", "no-such-policy"],
    ],
)
def test_cli_errors_are_one_line_and_exit_2(argv, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exit_info:
        cli.main(argv)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert "error:" in err and "Traceback" not in err


def test_help_shows_the_defaults(capsys):
    for job in ("evaluate", "reproduce"):
        with pytest.raises(SystemExit):
            cli.main([job, "--help"])
        assert "(default: runs/" in capsys.readouterr().out


def test_reproduce_without_figures_does_not_claim_it_wrote_figures(tmp_path, capsys):
    reproduce.reproduce(reproduce.ReproduceConfig(out=tmp_path, figures=False))
    said = capsys.readouterr().out.replace(str(tmp_path), "OUT")
    assert "figures" not in said and "metrics.json" in said
    written = sorted(p.name for p in tmp_path.iterdir())
    assert written == [".forcetrack-outputs.json", "metrics.json", "metrics.md"]


def test_a_rollout_at_another_dt_lasts_ten_seconds():
    from forcetrack.policies import ANNPFTICConfig, ANNPFTICPolicy
    from forcetrack.train.rollout import rollout

    trajectory = rollout(ANNPFTICPolicy(ANNPFTICConfig(dt=0.002)), {"dt": 0.002})
    assert len(trajectory.t) == 5000 and trajectory.t[-1] == pytest.approx(10.0)
