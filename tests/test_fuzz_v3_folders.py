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
