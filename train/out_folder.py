"""An output folder's ownership: what a job wrote there, and how it replaces it.

The rule (docs/output-folders.md): a job writes only its own files, into a new or empty folder
or over its own previous run, and never deletes what it did not write.

- ``MANIFEST_FILE`` (``.forcetrack-outputs.json``) lists, per job, the files (relative paths) it
  wrote; it is the only record of what is a job's. A folder without one must be empty
  (``check_owned``); one with it may also hold the user's files, which no job touches.
- ``commit``: moves a job's finished files from its staging folder into place, all or nothing,
  through a journal (``JOURNAL_FILE``): the files it replaces are first moved aside, and a
  process killed in between leaves a journal from which the next job on the folder completes the
  commit (``recover``). A problem found at commit time (a target that is the user's file, a
  symbolic link out of the folder, a folder that cannot be written) leaves ``out`` unchanged and
  keeps the finished work in a visible folder the message names.
- ``inside``: every path written or removed must have its real path inside the folder.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import sys
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

MANIFEST_FILE = ".forcetrack-outputs.json"
JOURNAL_FILE = ".forcetrack-commit.json"
STAGE_PREFIX = ".staging-"
ASIDE_PREFIX = ".replaced-"
STAGE_MARK = ".forcetrack-stage"  # inside a staging folder: it is a job's, removable
_SHOWN = 5  # files named in a refusal
# Bounds on a record file (manifest, journal, a run's config): a job lists tens to a few thousand
# files, each path a few dozen bytes, so these leave a wide margin and keep a crafted file from
# costing minutes (a 22 MB manifest took 98 s) before it is refused.
MAX_RECORD_BYTES = 4 * 2**20
MAX_LISTED = 100_000  # files in one manifest, all jobs together
MAX_PATH_CHARS = 1024  # one listed path


# --------------------------------------------------------------------------- reading records
def read_json_record(path: Path) -> Any:
    """The JSON value of one of our record files (``saved.read_json``: one line naming it for
    anything malformed); a symbolic link is refused too (a record is a file in the folder)."""
    from forcetrack.policies.residual.saved import read_json

    if path.is_symlink():
        raise ValueError(f"{path} is not a plain file")
    if path.is_file() and path.stat().st_size > MAX_RECORD_BYTES:
        raise ValueError(
            f"{path} is {path.stat().st_size / 2**20:.1f} MiB, more than a record file of ours "
            f"holds (at most {MAX_RECORD_BYTES // 2**20} MiB): not read"
        )
    return read_json(path)


def relative_path(value: Any, where: str) -> str:
    """``value`` if it is a relative path that stays inside the folder, else a ``ValueError``."""
    if not isinstance(value, str) or not value:
        raise ValueError(f"{where} must be a file path, got {value!r}")
    if len(value) > MAX_PATH_CHARS:
        raise ValueError(f"{where} is a path of {len(value)} characters, at most {MAX_PATH_CHARS}")
    if any(ord(c) < 32 or ord(c) == 127 for c in value):  # NUL, newlines, escapes: no file of ours
        raise ValueError(f"{where} holds a control character, got {value[:80]!r}")
    parts = Path(value).parts
    if Path(value).is_absolute() or ".." in parts or value != Path(value).as_posix():
        raise ValueError(f"{where} must be a path inside the folder, got {value!r}")
    return value


def read_manifest(out: Path) -> dict[str, list[str]] | None:
    """``out``'s manifest (job -> its files), ``None`` if there is none; ``ValueError`` naming
    the file and the key of anything malformed."""
    path = Path(out) / MANIFEST_FILE
    if not path.exists() and not path.is_symlink():
        return None
    return check_manifest(read_json_record(path), str(path))


def check_manifest(value: Any, where: str) -> dict[str, list[str]]:
    """``value`` if it is a manifest (job -> relative paths inside the folder, at most
    ``MAX_LISTED`` in all), else a ``ValueError`` naming ``where`` and the key."""
    if not isinstance(value, dict):
        kind = type(value).__name__
        raise ValueError(f"{where} must hold a JSON object of job: [files], got a {kind}")
    listed = sum(len(files) for files in value.values() if isinstance(files, list))
    if listed > MAX_LISTED:
        raise ValueError(f"{where} lists {listed} files, more than a job writes (at most "
                         f"{MAX_LISTED}): not read")  # fmt: skip
    for job, files in value.items():
        if not isinstance(files, list):
            raise ValueError(f"{where}: [{job!r}] must be a list of files")
        for k, name in enumerate(files):
            relative_path(name, f"{where}: [{job!r}][{k}]")
    return value


def inside(path: Path, out: Path) -> bool:
    """Whether ``path``'s real location (links followed, as a write would) is inside ``out``."""
    return Path(os.path.realpath(path)).is_relative_to(os.path.realpath(out))


def _listing(out: Path, names: Iterable[str]) -> str:
    names = sorted(names)
    shown = ", ".join(names[:_SHOWN])
    return shown + (f" and {len(names) - _SHOWN} more" if len(names) > _SHOWN else "")


def check_owned(out: Path) -> dict[str, list[str]]:
    """``out``'s manifest; a ``ValueError`` naming its files if ``out`` holds files but no
    manifest (they are someone else's: a job writes into a new or empty folder or over its own
    previous run). Call with the folder's lock held, after ``recover``."""
    out = Path(out)
    manifest = read_manifest(out)
    if manifest is not None or not out.is_dir():
        return manifest or {}
    held = [p.name + ("/" if p.is_dir() else "") for p in out.iterdir()]
    if held:
        raise ValueError(
            f"--out: {out} holds files no forcetrack job wrote ({_listing(out, held)}); a job "
            "writes only into a new or empty folder or over its own previous run: choose "
            "another folder"
        )
    return {}


# --------------------------------------------------------------------------------- committing
def _checked_targets(out: Path, rels: list[str], manifest: dict[str, list[str]]) -> list[str]:
    """Problems with writing ``rels`` into ``out`` (empty if none)."""
    ours = {name for files in manifest.values() for name in files}
    problems = []
    for rel in rels:
        target = out / rel
        if not inside(target.parent, out):
            problems.append(f"{target.parent} leads outside {out} (a symbolic link)")
        elif target.is_symlink():
            problems.append(f"{target} is a symbolic link")
        elif target.is_dir():
            problems.append(f"{target} is a folder, cannot write a file there")
        elif target.exists() and rel not in ours:
            problems.append(f"{target} is not a file a forcetrack job wrote; it is not replaced")
        else:
            parent = target.parent
            while not parent.exists():
                parent = parent.parent
            if not parent.is_dir() or not os.access(parent, os.W_OK | os.X_OK):
                problems.append(f"{parent} is not writable")
    return problems


def stale_files(out: Path, listed: Iterable[str], keep: set[str]) -> list[str]:
    """Of the files ``listed`` as a job's, those still there to remove (plain files whose real
    path is inside ``out``), less ``keep``."""
    return sorted(
        rel
        for rel in set(listed) - keep
        if (out / rel).is_file() and not (out / rel).is_symlink() and inside(out / rel, out)
    )


def _unwritable_parents(out: Path, rels: Iterable[str]) -> list[str]:
    return sorted(
        f"{(out / rel).parent} is not writable (its {Path(rel).name} cannot be replaced)"
        for rel in rels
        if not os.access((out / rel).parent, os.W_OK | os.X_OK)
    )


def keep_unsaved(stage: Path, out: Path, job: str) -> Path:
    """Rename the staging folder to a visible ``<job>-unsaved-<time>`` folder in ``out``."""
    slug = re.sub(r"[^A-Za-z0-9]+", "-", job).strip("-") or "job"
    kept = out / f"{slug}-unsaved-{time.strftime('%Y%m%dT%H%M%S')}"
    n = 1
    while kept.exists():
        n += 1
        kept = kept.with_name(f"{kept.name.split('.')[0]}.{n}")
    (stage / STAGE_MARK).unlink(missing_ok=True)
    os.replace(stage, kept)
    return kept


def write_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename (never half written),
    with the mode the user's umask gives."""
    from forcetrack.policies.residual.saved import temporary_beside

    path = Path(path)
    handle, tmp = temporary_beside(path)
    try:
        with os.fdopen(handle, "w") as stream:
            stream.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def commit(stage: Path, out: Path, job: str) -> None:
    """Move ``stage``'s files into ``out`` (see the module docstring)."""
    rels = sorted(
        p.relative_to(stage).as_posix()
        for p in stage.rglob("*")
        if p.is_file() and p.name != STAGE_MARK
    )
    manifest = read_manifest(out) or {}
    previous = manifest.get(job, [])
    stale = stale_files(out, previous, set(rels))
    problems = _checked_targets(out, rels, manifest)
    replaced = [rel for rel in rels if (out / rel).is_file()]
    problems += _unwritable_parents(out, [*stale, *replaced])
    if problems:
        kept = keep_unsaved(stage, out, job)
        raise ValueError(
            f"--out: {problems[0]}"
            + (f" (and {len(problems) - 1} more problems)" if len(problems) > 1 else "")
            + f"; {out} is unchanged, the finished output is kept in {kept}"
        )
    for name, files in manifest.items():  # a file another job listed is now this job's
        if name != job:
            manifest[name] = [f for f in files if f not in set(rels)]
    manifest[job] = rels
    aside = out / (ASIDE_PREFIX + stage.name.removeprefix(STAGE_PREFIX))
    moves = [[str(k), rel] for k, rel in enumerate(sorted({*stale, *replaced}))]
    journal = {"job": job, "stage": stage.name, "aside": aside.name, "moves": moves,
               "files": rels, "manifest": manifest, "phase": "aside"}  # fmt: skip
    write_atomic(out / JOURNAL_FILE, json.dumps(journal, indent=1))
    aside.mkdir()
    moved: list[list[str]] = []
    placed: list[str] = []
    try:
        for key, rel in moves:
            os.replace(out / rel, aside / key)
            moved.append([key, rel])
        journal["phase"] = "place"
        write_atomic(out / JOURNAL_FILE, json.dumps(journal, indent=1))
        for rel in rels:
            (out / rel).parent.mkdir(parents=True, exist_ok=True)
            os.replace(stage / rel, out / rel)
            placed.append(rel)
        _finish(out, journal)
    except BaseException as error:
        _roll_back(out, stage, aside, placed, moved)
        if isinstance(error, OSError):
            kept = keep_unsaved(stage, out, job)
            raise ValueError(
                f"--out: could not move {error.filename or 'a file'} into place "
                f"({error.strerror or error}); {out} is unchanged, the finished output is kept "
                f"in {kept}"
            ) from None
        raise
    if moves:  # never silently: say that an earlier output was replaced
        print(f"{out}: replaced the previous {job} output ({len(moves)} files)", file=sys.stderr)


def _finish(out: Path, journal: dict[str, Any]) -> None:
    """The commit's last steps (idempotent): the manifest, then the old files and the journal."""
    write_atomic(out / MANIFEST_FILE, json.dumps(journal["manifest"], indent=1) + "\n")
    shutil.rmtree(out / journal["aside"], ignore_errors=True)
    shutil.rmtree(out / journal["stage"], ignore_errors=True)
    (out / JOURNAL_FILE).unlink(missing_ok=True)


def _roll_back(
    out: Path, stage: Path, aside: Path, placed: list[str], moved: list[list[str]]
) -> None:
    """Undo a commit in this process: new files back to the stage, old files back in place."""
    for rel in placed:
        (stage / rel).parent.mkdir(parents=True, exist_ok=True)
        os.replace(out / rel, stage / rel)
    for key, rel in moved:
        os.replace(aside / key, out / rel)
    shutil.rmtree(aside, ignore_errors=True)
    (out / JOURNAL_FILE).unlink(missing_ok=True)


# --------------------------------------------------------------------------------- recovering
def _read_journal(out: Path) -> dict[str, Any]:
    path = out / JOURNAL_FILE
    journal = read_json_record(path)
    try:
        stage, aside = journal["stage"], journal["aside"]
        ok = (
            isinstance(stage, str) and stage.startswith(STAGE_PREFIX) and "/" not in stage
            and isinstance(aside, str) and aside.startswith(ASIDE_PREFIX) and "/" not in aside
            and journal["phase"] in ("aside", "place") and isinstance(journal["job"], str)
        )  # fmt: skip
        if len(journal["moves"]) + len(journal["files"]) > MAX_LISTED:
            raise ValueError(f"it moves more than {MAX_LISTED} files")
        for k, (key, rel) in enumerate(journal["moves"]):
            relative_path(rel, f"{path}: moves[{k}]")
            ok = ok and isinstance(key, str) and key.isdigit()
        for k, rel in enumerate(journal["files"]):
            relative_path(rel, f"{path}: files[{k}]")
        # the manifest it writes at the end: a crafted one would replace the folder's
        check_manifest(journal["manifest"], f"{path}: manifest")
    except (KeyError, TypeError, ValueError) as error:
        raise ValueError(f"{path} is not a commit journal of ours: {error}") from None
    if not ok:
        raise ValueError(f"{path} is not a commit journal of ours")
    return journal


def _a_jobs_folder(out: Path) -> bool:
    """Whether ``out`` is a job's folder: it holds a manifest, or nothing but a job's leftovers
    (staging folders, a journal). Only such a folder's leftovers are recovered or removed."""
    if (out / MANIFEST_FILE).is_file():
        return True
    leftovers = (STAGE_PREFIX, ASIDE_PREFIX, JOURNAL_FILE)
    return all(p.name.startswith(leftovers) for p in out.iterdir())


def _check_journal_targets(out: Path, journal: dict[str, Any]) -> None:
    """A journal may only move aside files a job listed and only place files inside ``out``:
    anything else is not a commit of ours (a crafted or foreign file), refused untouched."""
    listed = {rel for files in (read_manifest(out) or {}).values() for rel in files}
    foreign = [rel for _, rel in journal["moves"] if rel not in listed]
    outside = [rel for rel in journal["files"] if not inside((out / rel).parent, out)]
    if foreign or outside:
        what = (
            f"moves files no job listed ({_listing(out, foreign)})"
            if foreign
            else (f"places files outside the folder ({_listing(out, outside)})")
        )
        raise ValueError(
            f"{out / JOURNAL_FILE} is not a commit journal of ours: it {what}; nothing was done"
        )


def recover(out: Path) -> None:
    """Complete a commit a killed job left half done (its journal), and remove the staging
    folders of jobs killed before their commit; say what was done. Call with the lock held."""
    out = Path(out)
    if not out.is_dir() or not _a_jobs_folder(out):
        return  # someone else's folder: check_owned refuses it, nothing here touches it
    if (out / JOURNAL_FILE).exists() or (out / JOURNAL_FILE).is_symlink():
        journal = _read_journal(out)
        _check_journal_targets(out, journal)
        stage, aside = out / journal["stage"], out / journal["aside"]
        try:
            if journal["phase"] == "aside":
                aside.mkdir(exist_ok=True)
                for key, rel in journal["moves"]:
                    if not (aside / key).exists() and (out / rel).is_file():
                        os.replace(out / rel, aside / key)
            for rel in journal["files"]:
                if (stage / rel).is_file():
                    (out / rel).parent.mkdir(parents=True, exist_ok=True)
                    os.replace(stage / rel, out / rel)
            _finish(out, journal)
        except OSError as error:
            raise ValueError(
                f"--out: {out} holds a commit of {journal['job']} that was interrupted and "
                f"cannot be completed ({error.strerror or error}: {error.filename}); its new "
                f"files are in {stage}, the ones they replace in {aside}"
            ) from None
        print(
            f"{out}: completed the commit of an interrupted {journal['job']} run "
            f"({len(journal['files'])} files)",
            file=sys.stderr,
        )
    for folder in sorted(out.glob(STAGE_PREFIX + "*")):
        if folder.is_symlink() or not folder.is_dir():
            continue
        if (folder / STAGE_MARK).is_file():
            job = (folder / STAGE_MARK).read_text(errors="replace").strip() or "job"
            shutil.rmtree(folder, ignore_errors=True)
            print(f"{out}: removed the unfinished output of an interrupted {job} run",
                  file=sys.stderr)  # fmt: skip
        elif not any(folder.iterdir()):
            folder.rmdir()  # killed between creating it and marking it
