"""A training run's learning curve, ``training_curve.png``, from the files the run wrote.

Left: the return of every training episode (the ``Monitor`` files under ``monitor/``, in time
order across workers and resumed parts) with a moving mean; right: the validation evaluations
(``evaluations.npz``, the ``EvalCallback``'s). Each panel is drawn from what exists.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np


def _monitor_episodes(folder: Path) -> np.ndarray:
    """(return, length) of every training episode in ``folder/**/*.monitor.csv``, in time order.

    Each Monitor file starts with ``#{"t_start": …}`` and its ``t`` column counts from there, so
    absolute times interleave the workers and the resumed parts correctly.
    """
    rows = []
    for path in sorted(folder.glob("**/*.monitor.csv")):
        lines = path.read_text().splitlines()
        if len(lines) < 3:
            continue
        t_start = float(json.loads(lines[0].lstrip("#")).get("t_start", 0.0))
        for line in lines[2:]:
            fields = line.split(",")
            rows.append((t_start + float(fields[2]), float(fields[0]), float(fields[1])))
    if not rows:
        return np.zeros((0, 2))
    rows.sort()
    return np.array(rows)[:, 1:]


def plot_training_curve(out: str | Path) -> Path | None:
    """``training_curve.png``: training episodes (``monitor/``), validation (``evaluations.npz``).

    Two panels, each drawn from what exists (a short run may have no evaluation yet: that panel
    says so instead of staying empty).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    episodes = _monitor_episodes(out / "monitor")
    evaluations = out / "evaluations.npz"
    if not episodes.size and not evaluations.is_file():
        return None
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    ax = axes[0]
    if episodes.size:
        r, x = episodes[:, 0], np.cumsum(episodes[:, 1])
        window = max(1, min(50, r.size // 10))
        smooth = np.convolve(r, np.ones(window) / window, mode="valid")
        ax.plot(x, r, ".", ms=1, alpha=0.3, color="gray", label="training episodes")
        ax.plot(x[window - 1 :], smooth, color="C0", label=f"mean of {window}")
        ax.legend(fontsize=8)
    ax.set_xlabel("agent steps")
    ax.set_ylabel("episode return")
    ax.set_title("training (the training distribution)")
    ax = axes[1]
    if evaluations.is_file():
        data = np.load(evaluations)
        mean, std = data["results"].mean(axis=1), data["results"].std(axis=1)
        ax.errorbar(data["timesteps"], mean, yerr=std, color="C3", marker="o", ms=3,
                    label=f"validation set ({data['results'].shape[1]} episodes)")  # fmt: skip
        ax.legend(fontsize=8)
    else:
        ax.text(0.5, 0.5, "no validation evaluation yet", ha="center", transform=ax.transAxes)
    ax.set_xlabel("agent steps")
    ax.set_ylabel("mean episode return ± std")
    ax.set_title("validation (train.splits.VALIDATION)")
    fig.tight_layout()
    path = out / "training_curve.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
