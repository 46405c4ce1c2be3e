"""``forcetrack report``: the README's result tables are generated from the committed results."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from forcetrack.train import report
from forcetrack.train.cli import main as cli

ROOT = Path(__file__).resolve().parent.parent


def test_the_readme_tables_match_the_committed_results(capsys):
    assert cli(["report", "--check"]) == 0
    assert "up to date" in capsys.readouterr().out


def test_every_table_has_markers_in_the_readme():
    text = (ROOT / "README.md").read_text()
    for table in report.TABLES:
        assert report.marker(table) in text
        assert f"<!-- /report:{table.name} -->" in text


@pytest.fixture
def tree(tmp_path: Path) -> Path:
    """A copy of the README and of every table's sources."""
    shutil.copy(ROOT / "README.md", tmp_path / "README.md")
    for table in report.TABLES:
        for source in table.sources:
            (tmp_path / source).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy(ROOT / source, tmp_path / source)
    return tmp_path


def test_check_names_the_first_table_whose_result_changed(tree, capsys):
    metrics = json.loads((tree / "results/eval/runs.json").read_text())
    metrics[0]["rms_force_error_N"] += 1.0  # annpftic, nominal Case 1
    (tree / "results/eval/runs.json").write_text(json.dumps(metrics))
    readme = tree / "README.md"
    before = readme.read_text()
    assert cli(["report", "--check", "--readme", str(readme), "--root", str(tree)]) == 1
    assert "'eval'" in capsys.readouterr().err
    assert readme.read_text() == before  # --check writes nothing
    assert cli(["report", "--readme", str(readme), "--root", str(tree)]) == 0
    # one of 5 seeds of nominal Case 1 (0.020 N) + 1 N: (0.220 + 0.027) / 2 over the two cases
    assert "| annpftic | 0.124 |" in readme.read_text()
    assert cli(["report", "--check", "--readme", str(readme), "--root", str(tree)]) == 0


def test_a_hand_edit_of_a_generated_table_is_caught(tree, capsys):
    readme = tree / "README.md"
    readme.write_text(
        readme.read_text().replace("| 1 | ANNPFTIC | 50.04 |", "| 1 | ANNPFTIC | 50.05 |")
    )
    assert cli(["report", "--check", "--readme", str(readme), "--root", str(tree)]) == 1
    assert "'reproduce'" in capsys.readouterr().err


def test_a_new_table_is_one_registry_entry(tree):
    table = report.ReportTable("demo", ("results/metrics.json",), lambda root: "| a |\n|---|")
    text = f"x\n{report.marker(table)}\nold\n<!-- /report:demo -->\ny\n"
    new, changed = report.render_readme(text, tree, (table,))
    assert changed == ["demo"]
    assert new == f"x\n{report.marker(table)}\n| a |\n|---|\n<!-- /report:demo -->\ny\n"


def test_missing_markers_are_a_clear_error(tree):
    with pytest.raises(ValueError, match="no markers for table 'reproduce'"):
        report.render_readme("no tables here", tree)


@pytest.mark.parametrize(
    ("value", "text"),
    [(0.0377, "0.0377"), (0.0999, "0.0999"), (0.09996, "0.100"), (14.0, "14.0"), (3610.4, "3610"),
     (10512.0, "10500"), (2.6347, "2.63")],
)  # fmt: skip
def test_three_significant_digits(value, text):
    assert report.sig3(value) == text
