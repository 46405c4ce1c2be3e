"""A training run's journal: what its folder held when it started, written before it writes a
file (journal-first), so a run killed before it lists its files is listed by the next one.

``record_run`` (``train.rl.run_folder``) lists a run's files in the folder's manifest as it goes
(once its configuration is written, on Ctrl-C or SIGTERM, and when it ends), by comparing the
folder with what it held at the start. A process killed with SIGKILL lists nothing more; its
checkpoints, best model and monitor parts then sat unlisted, and the next run refused them as
no job's files. With the start's snapshot in ``RUN_JOURNAL``, the next run (which holds the
folder's lock, so no run is writing) applies ``record_run``'s own rule and says what it listed.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from forcetrack.train.jobs import lock_out_dir
from forcetrack.train.out_folder import read_json_record, read_manifest, relative_path, write_atomic
from forcetrack.train.rl.run_folder import RUN_JOURNAL, a_run_path, files_before, record_run


def start_listing(out: Path) -> dict[str, tuple[int, int]]:
    """``files_before(out)``, written to ``RUN_JOURNAL`` before the run writes a file: a run
    killed before it lists what it wrote (SIGKILL, a crash) leaves the journal, from which the
    next run on the folder lists the files (``recover_run``) instead of refusing them as no
    job's. Call with the folder's lock held."""
    before = files_before(out)
    write_atomic(out / RUN_JOURNAL, json.dumps({"job": "train", "before": before}) + "\n")
    return before


def _journal_before(path: Path) -> dict[str, tuple[int, int]]:
    value = read_json_record(path)
    before = value.get("before") if isinstance(value, dict) else None
    if not isinstance(before, dict):
        raise ValueError(f"{path} is not a run journal of ours (no 'before' object)")
    for rel, stamp in before.items():
        relative_path(rel, f"{path}: before[{rel[:60]!r}]")
        if not (isinstance(stamp, list) and len(stamp) == 2 and all(
            isinstance(n, int) and not isinstance(n, bool) for n in stamp
        )):  # fmt: skip
            raise ValueError(f"{path}: before[{rel!r}] must be [inode, mtime], got {stamp!r}")
    return {rel: (stamp[0], stamp[1]) for rel, stamp in before.items()}


def recover_run(out: Path) -> None:
    """List the files of a run that was killed before it listed them (its ``RUN_JOURNAL``,
    ``record_run``'s rule: the run's names written since it started), and say so. In a folder
    without a manifest only if every file there is a run's name (a journal in a user's folder
    claims nothing). Takes the folder's lock (no run is writing into it while this lists)."""
    path = Path(out) / RUN_JOURNAL
    if not (path.exists() or path.is_symlink()):
        return
    lock_out_dir(out)  # held to the process's end: a live run's journal is refused here
    before = _journal_before(path)
    manifest = read_manifest(out)
    if manifest is None and not all(map(a_run_path, files_before(out))):
        raise ValueError(
            f"{path}: a run journal in a folder holding files no run writes; nothing was "
            "listed (remove the journal if it is not a run's)"
        )
    listed = set((manifest or {}).get("train", []))
    record_run(out, before, finished=True)
    new = sorted(set(read_manifest(out)["train"]) - listed)
    if new:
        shown = ", ".join(new[:5]) + (f" and {len(new) - 5} more" if len(new) > 5 else "")
        print(
            f"{out}: listed {len(new)} files of a train run that was killed before it listed "
            f"them ({shown})",
            file=sys.stderr,
        )
