"""``forcetrack report``: the result tables of the README and the docs pages are generated from the
committed results."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from forcetrack.train import report
from forcetrack.train.cli import main as cli

ROOT = Path(__file__).resolve().parent.parent


def test_the_tables_match_the_committed_results(capsys):
    assert cli(["report", "--check"]) == 0
    assert "up to date" in capsys.readouterr().out


def test_every_table_has_markers_on_each_of_its_pages():
    for table in report.TABLES:
        assert table.pages, table.name
        for page in table.pages:
            text = (ROOT / page).read_text()
            assert report.marker(table) in text, (table.name, page)
            assert f"<!-- /report:{table.name} -->" in text, (table.name, page)


def test_the_readme_holds_the_reproduction_table():
    assert "README.md" in report.TABLES[0].pages and report.TABLES[0].name == "reproduce"


@pytest.fixture
def tree(tmp_path: Path) -> Path:
    """A copy of the README, of the docs pages and of every table's sources."""
    shutil.copy(ROOT / "README.md", tmp_path / "README.md")
    shutil.copytree(ROOT / "docs", tmp_path / "docs")
    for table in report.TABLES:
        for source in table.sources:
            (tmp_path / source).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy(ROOT / source, tmp_path / source)
    return tmp_path


def check(tree: Path) -> int:
    return cli(["report", "--check", "--pages", str(tree), "--root", str(tree)])


def test_check_names_the_first_table_whose_result_changed(tree, capsys):
    metrics = json.loads((tree / "results/eval/runs.json").read_text())
    metrics[0]["rms_force_error_N"] += 1.0  # annpftic, nominal Case 1
    (tree / "results/eval/runs.json").write_text(json.dumps(metrics))
    page = tree / "docs/robustness.md"
    before = page.read_text()
    assert check(tree) == 1
    assert "'eval' in docs/robustness.md" in capsys.readouterr().err
    assert page.read_text() == before  # --check writes nothing
    assert cli(["report", "--pages", str(tree), "--root", str(tree)]) == 0
    # one of 5 seeds of nominal Case 1 (0.020 N) + 1 N: (0.220 + 0.027) / 2 over the two cases
    assert "| annpftic | 0.124 |" in page.read_text()
    assert check(tree) == 0


@pytest.mark.parametrize("page", ["README.md", "docs/controllers.md"])
def test_a_hand_edit_of_a_generated_table_is_caught_on_every_page(tree, capsys, page):
    path = tree / page
    path.write_text(
        path.read_text().replace("| 1 | ANNPFTIC | 50.04 |", "| 1 | ANNPFTIC | 50.05 |")
    )
    assert check(tree) == 1
    assert f"'reproduce' in {page}" in capsys.readouterr().err
    assert cli(["report", "--pages", str(tree), "--root", str(tree)]) == 0
    assert "| 1 | ANNPFTIC | 50.04 |" in path.read_text()


def test_a_copy_of_a_table_on_a_page_it_is_not_placed_on_is_refused(tree, capsys):
    table = report.TABLES[0]
    block = f"{report.marker(table)}\n| old |\n<!-- /report:{table.name} -->\n"
    (tree / "docs/speed.md").write_text((tree / "docs/speed.md").read_text() + "\n" + block)
    with pytest.raises(SystemExit, match="2"):
        check(tree)
    err = capsys.readouterr().err
    assert "docs/speed.md" in err and "'reproduce'" in err


def test_a_new_table_is_one_registry_entry(tree):
    table = report.ReportTable(
        "demo", ("results/metrics.json",), lambda root: "| a |\n|---|", ("docs/demo.md",)
    )
    text = f"x\n{report.marker(table)}\nold\n<!-- /report:demo -->\ny\n"
    new, changed = report.render_page(text, tree, (table,))
    assert changed == ["demo"]
    assert new == f"x\n{report.marker(table)}\n| a |\n|---|\n<!-- /report:demo -->\ny\n"


def test_missing_markers_are_a_clear_error(tree, capsys):
    readme = tree / "README.md"
    readme.write_text(readme.read_text().replace("<!-- /report:reproduce -->", ""))
    with pytest.raises(SystemExit, match="2"):
        check(tree)
    assert "README.md: no markers for table 'reproduce'" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("value", "text"),
    [(0.0377, "0.0377"), (0.0999, "0.0999"), (0.09996, "0.100"), (14.0, "14.0"), (3610.4, "3610"),
     (10512.0, "10500"), (2.6347, "2.63")],
)  # fmt: skip
def test_three_significant_digits(value, text):
    assert report.sig3(value) == text


@pytest.mark.parametrize(
    ("key", "value", "message"),
    [
        ("rms_force_error_N", "0.1", "[7]['rms_force_error_N'] must be a number, got '0.1'"),
        ("rms_force_error_N", None, "[7]['rms_force_error_N'] must be a number, got None"),
        ("overshoot_pct", True, "[7]['overshoot_pct'] must be a number, got True"),
        ("diverged", 0, "[7]['diverged'] must be true or false, got 0"),
        ("seed", 1.5, "[7]['seed'] must be an integer"),
        ("theta_final", [1.0], "[7]['theta_final'] must be a list of two numbers"),
        ("settling_time_s", ..., "[7]['settling_time_s'] must be a number, got nothing"),
        # fuzz round: 10**400 was an OverflowError naming no record (or accepted, unused)
        ("rms_force_error_N", 10**400, "[7]['rms_force_error_N'] must be a number"),
        ("rms_free_space_error_mm", 10**400, "[7]['rms_free_space_error_mm'] must be a number"),
    ],
)
def test_a_malformed_metric_is_refused_naming_file_record_and_key(
    tree, capsys, key, value, message
):
    # Before: summarize dropped a string or None silently (the table changed) and read a boolean
    # as 1.0; a missing key named no record.
    runs = json.loads((tree / "results/eval/runs.json").read_text())
    if value is ...:
        del runs[7][key]
    else:
        runs[7][key] = value
    (tree / "results/eval/runs.json").write_text(json.dumps(runs))
    with pytest.raises(SystemExit, match="2"):
        check(tree)
    lines = [line for line in capsys.readouterr().err.splitlines() if "error:" in line]
    assert len(lines) == 1 and "results/eval/runs.json" in lines[0] and message in lines[0], lines


def _link_page(tree: Path, target: Path) -> Path:
    page = tree / "docs/robustness.md"
    target.write_text(page.read_text().replace("| annpftic |", "| annpftic (stale) |", 1))
    page.unlink()
    page.symlink_to(target)
    return page


def test_a_symlinked_page_inside_the_pages_is_written_through(tree):
    # Before: the link was replaced by a regular file.
    (tree / "shared").mkdir()
    page = _link_page(tree, tree / "shared/robustness.md")
    assert cli(["report", "--pages", str(tree), "--root", str(tree)]) == 0
    assert page.is_symlink() and "(stale)" not in page.read_text()
    assert check(tree) == 0


def test_a_symlinked_page_out_of_the_pages_is_refused(tree, tmp_path_factory, capsys):
    outside = tmp_path_factory.mktemp("elsewhere") / "robustness.md"
    page = _link_page(tree, outside)
    before = outside.read_text()
    readme = (tree / "README.md").read_text()
    (tree / "README.md").write_text(readme.replace("| 1 | ANNPFTIC | 50.04 |", "| 1 | X | 5 |"))
    with pytest.raises(SystemExit, match="2"):
        cli(["report", "--pages", str(tree), "--root", str(tree)])
    err = capsys.readouterr().err
    assert "docs/robustness.md" in err and "outside" in err, err
    assert page.is_symlink() and outside.read_text() == before
    assert "| 1 | X | 5 |" in (tree / "README.md").read_text()  # no page written


def test_run_metrics_are_what_evaluate_writes():
    from forcetrack.train.metrics import FAILURE_FLAGS, RUN_METRICS

    runs = json.loads((ROOT / "results/eval/runs.json").read_text())
    labels = {"policy", "scenario", "seed", "theta_final", "true_wall_position"}
    assert set(runs[0]) == labels | set(FAILURE_FLAGS) | set(RUN_METRICS)
