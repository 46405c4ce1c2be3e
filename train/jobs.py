"""What every job shares: argparse-style errors; output folders checked first, written atomically.

- ``run_cli``: parse, run, and report a bad input as ``prog: error: …`` with exit status 2 (as
  argparse does for its own errors) instead of a traceback.
- ``check_out_dir``: refuse an output folder that cannot be written *before* any work is done,
  and take its lock (an advisory ``flock`` on the folder itself, held until the process ends): a
  second job on the same folder is refused while the first runs;
  A folder holding files but no ``.forcetrack-outputs.json`` (the list of what each job wrote)
  is refused: a job writes only into a new or empty folder or over its own previous run
  (``train.out_folder``);
- ``staged_output``: the job writes into a hidden staging folder inside ``--out``; only when all
  of it is written are the files moved into place, all or nothing (``train.out_folder.commit``),
  and the files an earlier run of the *same* job listed that this run did not write (a plot of
  another suite, a file of an older release) are removed: a folder never mixes two runs of a
  job. No other file is replaced or removed;
- ``write_atomic``: one file through a temporary file and a rename;
- ``interruptible``: SIGTERM ends a job as Ctrl-C does (its ``finally`` blocks run, no staging
  folder is left), and ``run_cli`` reports either as one line, exit status 130.
- ``RUNS``: the ignored folder jobs write into by default; ``results/`` (committed) only when
  asked with ``--out``.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import shutil
import signal
import sys
import tempfile
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

from forcetrack.train.out_folder import MANIFEST_FILE as MANIFEST_FILE
from forcetrack.train.out_folder import (
    STAGE_MARK,
    STAGE_PREFIX,
    check_owned,
    commit,
    inside,
    recover,
)
from forcetrack.train.out_folder import write_atomic as write_atomic

RUNS = Path("runs")
# Errors that are the user's input (a value, a path), reported without a traceback. Anything else
# is a bug and keeps its traceback.
USER_ERRORS = (ValueError, OSError)
INTERRUPTED = 130  # the shell's status for a job ended by SIGINT


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """``--help`` shows each option's default and keeps the description's line breaks."""

    # The descriptions are the modules' docstrings: their RST ``literals`` read as `literals`.
    def _format_text(self, text: str) -> str:
        return super()._format_text(text.replace("``", "`"))

    def _expand_help(self, action: argparse.Action) -> str:
        return super()._expand_help(action).replace("``", "`")

    def _get_help_string(self, action: argparse.Action) -> str | None:
        # A default of None means "see the help text", which says what happens then.
        if action.default is None:
            return action.help
        return super()._get_help_string(action)


def _int_at_least(text: str, minimum: int, meaning: str) -> int:
    """``text`` as an integer ≥ ``minimum``, or argparse's error saying it must be ``meaning``."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be {meaning}, got {text!r}") from None
    if value < minimum:
        raise argparse.ArgumentTypeError(f"must be {meaning}, got {text!r}")
    return value


def positive_int(text: str) -> int:
    """argparse type: an integer ≥ 1."""
    return _int_at_least(text, 1, "a positive integer")


def non_negative_int(text: str) -> int:
    """argparse type: an integer ≥ 0 (a seed)."""
    return _int_at_least(text, 0, "an integer >= 0")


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

    A subcommand may set ``parser`` in its defaults so that its own usage line is shown. Ctrl-C
    or SIGTERM ends the job with one line and exit status 130 (its files are cleaned up by the
    job's own ``finally`` blocks), never a traceback.
    """
    args = parser.parse_args(argv)
    run = job or args.func
    try:
        with interruptible():
            return int(run(args))
    except USER_ERRORS as problem:
        getattr(args, "parser", parser).error(str(problem))
        raise AssertionError("unreachable") from problem  # parser.error exits
    except KeyboardInterrupt:
        print(f"{getattr(args, 'parser', parser).prog}: interrupted", file=sys.stderr)
        return INTERRUPTED


class _Signals:
    """Whether a job records the signals that interrupt it (``watching``), and whether one came
    (``received``): a ``KeyboardInterrupt`` raised by a plug-in's own code is then told apart from
    a real Ctrl-C (``real_interrupt``)."""

    watching = 0
    received = False


def _stop(signum: int, frame: Any) -> None:
    _Signals.received = True
    raise KeyboardInterrupt(f"signal {signum}")


def real_interrupt() -> bool:
    """Whether a ``KeyboardInterrupt`` caught now came from Ctrl-C or SIGTERM, not from code that
    raised it; where no job records the signals (a library call), every one is taken as real."""
    return _Signals.received or not _Signals.watching


def watch_interrupts(sigterm: bool = True) -> dict[int, Any]:
    """Record Ctrl-C (SIGINT, where Python's own handler is in place: an ignored SIGINT stays
    ignored) and, if ``sigterm``, SIGTERM, each raising ``KeyboardInterrupt`` as Ctrl-C does;
    returns the handlers replaced. ``ValueError`` outside the main thread."""
    previous = {}
    if sigterm:
        previous[signal.SIGTERM] = signal.signal(signal.SIGTERM, _stop)
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        previous[signal.SIGINT] = signal.signal(signal.SIGINT, _stop)
    _Signals.watching += 1
    return previous


@contextlib.contextmanager
def interruptible() -> Iterator[None]:
    """SIGTERM raises ``KeyboardInterrupt`` in the main thread while inside (as Ctrl-C does);
    both are recorded (``real_interrupt``)."""
    try:
        previous = watch_interrupts()
    except ValueError:  # not the main thread: leave signals alone
        yield
        return
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        _Signals.watching -= 1
        if not _Signals.watching:
            _Signals.received = False


def check_out_dir(out: Path, subfolders: Sequence[str] = ()) -> Path:
    """``out`` if it is (or can be made) a writable folder, its ``subfolders`` too; else raise.

    Called before a job starts, so a bad ``--out`` costs nothing; takes ``out``'s lock
    (``lock_out_dir``), so that a second job on it is refused while this one runs.
    """
    out = check_writable(out, subfolders)
    lock_out_dir(out)
    recover(out)
    check_owned(out)
    return out


def check_writable(folder: Path, subfolders: Sequence[str] = (), option: str = "--out") -> Path:
    """``folder`` if it is (or can be made) a writable folder, its ``subfolders`` too; else a
    ``ValueError`` naming ``option``. Creates nothing."""
    folder = Path(folder)
    for path in (folder, *(folder / sub for sub in subfolders)):
        if path.exists() and not path.is_dir():
            raise ValueError(f"{option}: {path} exists and is not a folder")
        if path != folder and not inside(path, folder):
            raise ValueError(f"{option}: {path} leads outside {folder} (a symbolic link)")
        existing = path
        while not existing.exists():
            existing = existing.parent
        if not existing.is_dir() or not os.access(existing, os.W_OK | os.X_OK):
            raise ValueError(f"{option}: {existing} is not writable")
    return folder


def check_out_file(
    path: Path, option: str = "--out", ours: Callable[[Path], bool] | None = None
) -> Path:
    """``path`` if a file can be written there: not a folder, its folder writable, and either
    new or a file this job wrote before (``ours(path)``: its content is the job's result). A
    job never replaces a file it did not write."""
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{option}: {path} is a folder, not a file")
    if (path.exists() or path.is_symlink()) and (ours is None or not ours(path)):
        raise ValueError(
            f"{option}: {path} exists and is not a result of this job; choose another path, or "
            "move that file away first"
        )
    check_writable(path.parent, option=option)
    return path


_LOCKS: dict[Path, int] = {}  # folder -> the open lock file this process holds


def lock_out_dir(out: Path) -> None:
    """Hold an advisory ``flock`` on the folder ``out`` until the process ends or
    ``unlock_out_dir``; ``ValueError`` if another process holds it. Creates ``out``.

    A lock on the folder itself, not on a file in it, leaves nothing behind."""
    import fcntl

    out = Path(out)
    key = out.resolve()
    if key in _LOCKS:
        return
    out.mkdir(parents=True, exist_ok=True)
    handle = os.open(out, os.O_RDONLY)
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        os.close(handle)
        raise ValueError(
            f"--out: {out} is in use by another job; wait for it to end or choose another folder"
        ) from None
    _LOCKS[key] = handle


def unlock_out_dir(out: Path) -> None:
    """Give back the lock ``lock_out_dir`` took (a no-op if this process holds none)."""
    handle = _LOCKS.pop(Path(out).resolve(), None)
    if handle is not None:
        os.close(handle)


@contextlib.contextmanager
def staged_output(out: Path, job: str = "job") -> Iterator[Path]:
    """Yield a staging folder; on success ``out`` holds its files (same relative paths).

    All or nothing (``out_folder.commit``): every target is checked first (a file the user
    wrote, or a path leading out of ``out``, is refused, the finished work then kept in a named
    folder), the files replaced are kept aside until all moves succeeded; files of an earlier
    run of ``job`` that this run did not write are removed (see the module docstring). On an
    exception (Ctrl-C and SIGTERM included) nothing in ``out`` changes, and the staging folder
    is removed.
    """
    out = Path(out)
    lock_out_dir(out)
    recover(out)
    check_owned(out)
    stage = Path(tempfile.mkdtemp(prefix=STAGE_PREFIX, dir=out))
    (stage / STAGE_MARK).write_text(job + "\n")
    try:
        yield stage
        commit(stage, out, job)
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
