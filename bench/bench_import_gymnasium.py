"""What forcetrack's Gymnasium plugin adds to ``import gymnasium`` (and to interpreter start).

    python bench/bench_import_gymnasium.py [--runs 40] [--python PY ...]

Each ``--python`` (default: this interpreter) runs fresh interpreters, interleaved, outside the
repo: ``python -c pass`` and ``python -c "import gymnasium"``, with the plugin and with
``FORCETRACK_NO_GYMNASIUM_PLUGIN=1`` (the hook still installed, its entry points skipped). It
prints the median and minimum CPU time (user + system) of each, not the wall time, which on a
shared machine mostly measures the other jobs. An interpreter without forcetrack (a plain venv
with gymnasium) is the baseline for interpreter start. ``PYTHONPATH`` is unset: the
installation is measured, not a checkout.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile

OPT_OUT = "FORCETRACK_NO_GYMNASIUM_PLUGIN"


def variants(pythons: list[str]) -> dict[str, tuple[str, str, dict[str, str]]]:
    """Label -> (interpreter, code, extra environment)."""
    table = {}
    for python in pythons:
        table[f"{python}: start"] = (python, "pass", {})
        table[f"{python}: import gymnasium, opt-out"] = (python, "import gymnasium", {OPT_OUT: "1"})
        table[f"{python}: import gymnasium"] = (python, "import gymnasium", {})
    return table


def measure(table: dict[str, tuple[str, str, dict[str, str]]], runs: int) -> dict[str, list]:
    base = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", OPT_OUT)}
    times: dict[str, list] = {label: [] for label in table}
    with tempfile.TemporaryDirectory() as outside:
        for _ in range(runs):
            for label, (python, code, env) in table.items():
                before = _children_cpu()
                subprocess.run([python, "-c", code], cwd=outside, env={**base, **env}, check=True)
                times[label].append(_children_cpu() - before)
    return times


def _children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=40)
    parser.add_argument("--python", nargs="+", default=[sys.executable])
    args = parser.parse_args()
    for label, values in measure(variants(args.python), args.runs).items():
        median, best = statistics.median(values) * 1e3, min(values) * 1e3
        print(f"{label:60s} median {median:6.1f} ms   min {best:6.1f} ms")


if __name__ == "__main__":
    main()
