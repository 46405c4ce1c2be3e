"""What every job shares: argparse-style errors; output folders checked first, written atomically.

- ``run_cli``: parse, run, and report a bad input as ``prog: error: …`` with exit status 2 (as
  argparse does for its own errors) instead of a traceback.
- ``check_out_dir``: refuse an output folder that cannot be written *before* any work is done,
  and take its lock (an advisory ``flock`` on the folder itself, held until the process ends): a
  second job on the same folder is refused while the first runs;
- ``staged_output``: the job writes into a hidden staging folder inside ``--out``; only when all
  of it is written are the files moved into place, all or nothing (the files they replace are
  kept aside and put back if any move fails), and the files an earlier run of the *same* job left
  there that this run did not write (a plot of another suite, a file of an older release) are
  removed: a folder never mixes two runs of a job. What each job wrote is listed in
  ``.forcetrack-outputs.json``; for a folder written before that list existed, the job's
  ``owned`` name patterns say what was its;
- ``write_atomic``: one file through a temporary file and a rename;
- ``interruptible``: SIGTERM ends a job as Ctrl-C does (its ``finally`` blocks run, no staging
  folder is left), and ``run_cli`` reports either as one line, exit status 130.
- ``RUNS``: the ignored folder jobs write into by default; ``results/`` (committed) only when
  asked with ``--out``.
"""

from __future__ import annotations

import argparse
import contextlib
import fnmatch
import json
import os
import shutil
import signal
import sys
import tempfile
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

RUNS = Path("runs")
# Errors that are the user's input (a value, a path), reported without a traceback. Anything else
# is a bug and keeps its traceback.
USER_ERRORS = (ValueError, OSError)
MANIFEST_FILE = ".forcetrack-outputs.json"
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


@contextlib.contextmanager
def interruptible() -> Iterator[None]:
    """SIGTERM raises ``KeyboardInterrupt`` in the main thread while inside (as Ctrl-C does)."""

    def stop(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt(f"signal {signum}")

    try:
        previous = signal.signal(signal.SIGTERM, stop)
    except ValueError:  # not the main thread: leave signals alone
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def check_out_dir(out: Path, subfolders: Sequence[str] = ()) -> Path:
    """``out`` if it is (or can be made) a writable folder, its ``subfolders`` too; else raise.

    Called before a job starts, so a bad ``--out`` costs nothing; takes ``out``'s lock
    (``lock_out_dir``), so that a second job on it is refused while this one runs.
    """
    out = check_writable(out, subfolders)
    lock_out_dir(out)
    return out


def check_writable(folder: Path, subfolders: Sequence[str] = (), option: str = "--out") -> Path:
    """``folder`` if it is (or can be made) a writable folder, its ``subfolders`` too; else a
    ``ValueError`` naming ``option``. Creates nothing."""
    folder = Path(folder)
    for path in (folder, *(folder / sub for sub in subfolders)):
        if path.exists() and not path.is_dir():
            raise ValueError(f"{option}: {path} exists and is not a folder")
        existing = path
        while not existing.exists():
            existing = existing.parent
        if not existing.is_dir() or not os.access(existing, os.W_OK | os.X_OK):
            raise ValueError(f"{option}: {existing} is not writable")
    return folder


def check_out_file(path: Path, option: str = "--out") -> Path:
    """``path`` if a file can be written there (not a folder, its folder writable)."""
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{option}: {path} is a folder, not a file")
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


def _read_manifest(out: Path) -> dict[str, list[str]]:
    try:
        manifest = json.loads((out / MANIFEST_FILE).read_text())
    except (OSError, ValueError):
        return {}
    return manifest if isinstance(manifest, dict) else {}


def _previous_outputs(out: Path, job: str, owned: Sequence[str]) -> set[Path]:
    """The files an earlier run of ``job`` left in ``out`` (its manifest entry, else by name)."""
    manifest = _read_manifest(out)
    if job in manifest and isinstance(manifest[job], list):
        root = out.resolve()
        listed = {out / name for name in manifest[job] if isinstance(name, str)}
        # Only files inside ``out``: the list is a file in the folder, not to be trusted further.
        return {p for p in listed if p.is_file() and p.resolve().is_relative_to(root)}
    found = set()
    for path in out.rglob("*"):
        rel = path.relative_to(out).as_posix()
        if (
            path.is_file()
            and not rel.startswith(".")
            and "/." not in rel
            and any(fnmatch.fnmatch(rel, pattern) for pattern in owned)
        ):
            found.add(path)
    return found


@contextlib.contextmanager
def staged_output(out: Path, job: str = "job", owned: Sequence[str] = ()) -> Iterator[Path]:
    """Yield a staging folder; on success ``out`` holds its files (same relative paths).

    All or nothing: every target is checked first, the files replaced are kept aside until all
    moves succeeded (and put back otherwise); files of an earlier run of ``job`` that this run
    did not write are removed (see the module docstring). On an exception (Ctrl-C and SIGTERM
    included) nothing in ``out`` changes, and the staging folder is removed either way.
    """
    out = Path(out)
    lock_out_dir(out)
    stage = Path(tempfile.mkdtemp(prefix=".staging-", dir=out))
    try:
        yield stage
        _commit(stage, out, job, owned)
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def _commit(stage: Path, out: Path, job: str, owned: Sequence[str]) -> None:
    files = sorted(path for path in stage.rglob("*") if path.is_file())
    targets = [out / path.relative_to(stage) for path in files]
    for target in targets:  # check every target before moving any file
        if target.is_dir():
            raise ValueError(f"--out: {target} is a folder, cannot write a file there")
        parent = target.parent
        while not parent.exists():
            parent = parent.parent
        if not parent.is_dir() or not os.access(parent, os.W_OK | os.X_OK):
            raise ValueError(f"--out: {parent} is not writable")
    stale = _previous_outputs(out, job, owned) - set(targets)
    manifest = _read_manifest(out)
    manifest[job] = sorted(t.relative_to(out).as_posix() for t in targets)
    aside = Path(tempfile.mkdtemp(prefix=".replaced-", dir=out))
    moved: list[tuple[Path, Path]] = []  # (kept aside, original place)
    placed: list[Path] = []
    try:
        for k, old in enumerate(sorted(stale | {t for t in targets if t.exists()})):
            keep = aside / str(k)
            os.replace(old, keep)
            moved.append((keep, old))
        for path, target in zip(files, targets, strict=True):
            target.parent.mkdir(parents=True, exist_ok=True)
            os.replace(path, target)
            placed.append(target)
        write_atomic(out / MANIFEST_FILE, json.dumps(manifest, indent=1) + "\n")
        if moved:  # never silently: say that an earlier output was replaced
            print(
                f"{out}: replaced the previous {job} output ({len(moved)} files)", file=sys.stderr
            )
    except BaseException:
        for target in placed:
            target.unlink(missing_ok=True)
        for keep, old in moved:
            os.replace(keep, old)
        raise
    finally:
        shutil.rmtree(aside, ignore_errors=True)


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
    path = Path(path)
    handle, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(handle, "w") as stream:
            stream.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
