"""``forcetrack sweep`` on a local Ray (2 CPUs): a tiny seeds sweep and a tiny baseline search."""

from __future__ import annotations

import json

import pytest

ray = pytest.importorskip("ray")
pytest.importorskip("optuna")


@pytest.fixture
def no_ray_left():
    """Every test here shuts Ray down, even when it fails."""
    yield
    if ray.is_initialized():
        ray.shutdown()


@pytest.mark.slow
def test_tiny_seed_sweep_end_to_end_and_resume(tmp_path, no_ray_left):
    from forcetrack.train.study import sweep

    argv = [
        "seeds", "--seeds", "0", "1", "--timesteps", "1024", "--eval-freq", "512",
        "--checkpoint-freq", "512", "--hp", "n_envs=4", "--hp", "n_steps=64",
        "--hp", "batch_size=64", "--hp", "n_epochs=1", "--num-cpus", "2",
        "--storage", str(tmp_path / "ray"), "--out", str(tmp_path / "study"),
    ]  # fmt: skip
    assert sweep.main(argv) == 0
    assert not ray.is_initialized()
    gathered = json.loads((tmp_path / "study" / "seeds.json").read_text())
    assert sorted(gathered["seeds"]) == ["0", "1"]
    for record in gathered["seeds"].values():
        assert record["train_summary"]["timesteps"] >= 1024
        assert record["validation"]["episodes"] == 24
    # The same command again restores the finished experiment instead of training anew.
    assert sweep.main(argv) == 0
    again = json.loads((tmp_path / "study" / "seeds.json").read_text())
    assert again["seeds"] == gathered["seeds"]


@pytest.mark.slow
def test_tiny_baseline_search_writes_the_tuned_gains(tmp_path, no_ray_left, monkeypatch, capsys):
    from forcetrack.train.study import sweep, tune_baseline

    monkeypatch.setattr(tune_baseline, "EPISODES_PER_TRIAL", 2)
    out = tmp_path / "tuned.json"
    argv = ["baseline", "--trials", "2", "--num-cpus", "2", "--storage", str(tmp_path / "ray"),
            "--out", str(out)]  # fmt: skip
    assert sweep.main(argv) == 0
    # Our lines per started and finished trial instead of Tune's tables.
    printed = capsys.readouterr().out
    assert "trial 2 of 2 finished" in printed and "Trial status" not in printed
    assert "trial 1 of 2 started (a fresh worker compiles the kernels first)" in printed
    payload = json.loads(out.read_text())
    assert payload["trials"] == 2
    assert payload["validation"]["episodes"] == 24
    gains = tune_baseline.load_tuned_gains(out)
    # Every gain lies in the residual box around §5's gains.
    assert 70.0 <= gains.B <= 140.0 and 330.0 / 4 <= gains.K <= 660.0
    with pytest.raises(ValueError, match="not found"):
        tune_baseline.load_tuned_gains(tmp_path / "missing.json")


@pytest.mark.slow
def test_evaluate_on_ray_tasks_gives_the_vector_backends_metrics(no_ray_left):
    from forcetrack.train.evaluate import evaluate
    from forcetrack.train.scenarios import get_suite

    suite = get_suite("tiny")
    on_ray = evaluate(["annpftic", "aftic"], suite, seeds=2, workers=2, progress=False,
                      backend="ray")  # fmt: skip
    local = evaluate(["annpftic", "aftic"], suite, seeds=2, progress=False, backend="vector")
    assert not ray.is_initialized()  # the local Ray it started is shut down
    assert [(r["policy"], r["scenario"], r["seed"]) for r in on_ray] == [
        (r["policy"], r["scenario"], r["seed"]) for r in local
    ]
    assert [r["rms_force_error_N"] for r in on_ray] == [r["rms_force_error_N"] for r in local]


def test_sweep_help_documents_the_local_and_the_cluster_mode(capsys):
    from forcetrack.train.cli import main

    with pytest.raises(SystemExit) as exit_info:
        main(["sweep", "--help"])
    assert exit_info.value.code == 0
    text = capsys.readouterr().out
    assert "Local mode (default)" in text and "--address" in text and "ray start --head" in text
    assert "Resumable" in text
