"""What every job shares: argparse-style errors; output folders checked first, written atomically.

- ``run_cli``: parse, run, and report a bad input as ``prog: error: …`` with exit status 2 (as
  argparse does for its own errors) instead of a traceback.
- ``check_out_dir``: refuse an output folder that cannot be written *before* any work is done.
- ``staged_output``: the job writes into a hidden staging folder inside ``--out``; only when all
  of it is written are the files moved into place (``os.replace``, atomic per file), after
  checking that every target can be replaced, so a failure leaves the old results whole.
- ``RUNS``: the ignored folder jobs write into by default; ``results/`` (committed) only when
  asked with ``--out``.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

RUNS = Path("runs")
# Errors that are the user's input (a value, a path), reported without a traceback. Anything else
# is a bug and keeps its traceback.
USER_ERRORS = (ValueError, OSError)


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """``--help`` shows each option's default and keeps the description's line breaks."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        # A default of None means "see the help text", which says what happens then.
        if action.default is None:
            return action.help
        return super()._get_help_string(action)


def positive_int(text: str) -> int:
    """argparse type: an integer ≥ 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}")
    return value


def out_path(text: str) -> Path:
    """argparse type: a non-empty path (``""`` would silently mean the current folder)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("must be a folder path, got an empty string")
    return Path(text)


def run_cli(
    parser: argparse.ArgumentParser,
    argv: Sequence[str] | None,
    job: Callable[[argparse.Namespace], int] | None = None,
) -> int:
    """Parse ``argv`` and run ``job`` (or ``args.func``); user errors exit 2 with a message.

    A subcommand may set ``parser`` in its defaults so that its own usage line is shown.
    """
    args = parser.parse_args(argv)
    run = job or args.func
    try:
        return int(run(args))
    except USER_ERRORS as problem:
        getattr(args, "parser", parser).error(str(problem))
        raise AssertionError("unreachable") from problem  # parser.error exits


def check_out_dir(out: Path, subfolders: Sequence[str] = ()) -> Path:
    """``out`` if it is (or can be made) a writable folder, its ``subfolders`` too; else raise.

    Called before a job starts, so a bad ``--out`` costs nothing.
    """
    out = Path(out)
    for folder in (out, *(out / sub for sub in subfolders)):
        if folder.exists() and not folder.is_dir():
            raise ValueError(f"--out: {folder} exists and is not a folder")
        existing = folder
        while not existing.exists():
            existing = existing.parent
        if not existing.is_dir() or not os.access(existing, os.W_OK | os.X_OK):
            raise ValueError(f"--out: {existing} is not writable")
    return out


@contextlib.contextmanager
def staged_output(out: Path) -> Iterator[Path]:
    """Yield a staging folder; on success move all its files into ``out`` (same relative paths).

    On an exception nothing in ``out`` changes, and the staging folder is removed either way.
    """
    out.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(prefix=".staging-", dir=out))
    try:
        yield stage
        files = sorted(path for path in stage.rglob("*") if path.is_file())
        targets = [out / path.relative_to(stage) for path in files]
        for target in targets:  # all or nothing: check every target before moving any file
            if target.is_dir():
                raise ValueError(f"--out: {target} is a folder, cannot write a file there")
            target.parent.mkdir(parents=True, exist_ok=True)
            if not os.access(target.parent, os.W_OK | os.X_OK):
                raise ValueError(f"--out: {target.parent} is not writable")
        for path, target in zip(files, targets, strict=True):
            os.replace(path, target)
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def available_memory() -> int | None:
    """Bytes of memory available to a new allocation (Linux ``MemAvailable``), if known."""
    with contextlib.suppress(OSError, ValueError):
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    with contextlib.suppress(AttributeError, ValueError, OSError):
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    return None


def write_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename (never half written)."""
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text)
    tmp.replace(path)
