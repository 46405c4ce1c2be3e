"""Where the jobs find the files they read: the released data, and the source checkout if any.

The released data are committed under ``results/`` and ship in the wheel as package data
(``forcetrack/results/``, ``pyproject.toml``'s ``package-data``), as does rl-zoo's
``hyperparams/ppo.yml``: ``annpftic-tuned``'s gains
(``annpftic_tuned.json``, also the default base of ``forcetrack train``) and the three released
residual agents, each ``model.zip`` with its ``vecnormalize.npz`` and ``residual_config.json``.
``forcetrack.results`` maps to the repository's ``results/`` as ``forcetrack.train`` maps to
``train/``, so the same relative path finds them in a checkout, an editable and a wheel install.
"""

from __future__ import annotations

from pathlib import Path

__all__ = [
    "DYNAMIC_AGENT",
    "PPO_HYPERPARAMS",
    "RELEASED_FILES",
    "RESIDUAL_AGENT",
    "RESULTS",
    "ROBUST_AGENT",
    "TUNED_GAINS_FILE",
    "source_checkout",
]

_PACKAGE = Path(__file__).resolve().parent.parent  # the checkout, or site-packages/forcetrack
RESULTS = _PACKAGE / "results"
# Every released file, relative to results/: what the wheel ships (tests/test_wheel.py checks
# that pyproject.toml's package-data lists exactly these).
RELEASED_FILES = (
    "annpftic_tuned.json",
    *(
        f"{agent}/{name}"
        for agent in ("residual", "residual_robust", "residual_dynamic")
        for name in ("model.zip", "vecnormalize.npz", "residual_config.json")
    ),
)
TUNED_GAINS_FILE = RESULTS / "annpftic_tuned.json"
RESIDUAL_AGENT = RESULTS / "residual" / "model.zip"  # the first study's residual on tuned
ROBUST_AGENT = RESULTS / "residual_robust" / "model.zip"  # the second study's, on robust
DYNAMIC_AGENT = RESULTS / "residual_dynamic" / "model.zip"  # the third's, on robust-dynamic
# rl-baselines3-zoo's hyperparameters for the residual env (its -conf file).
PPO_HYPERPARAMS = _PACKAGE / "hyperparams" / "ppo.yml"


def source_checkout() -> Path | None:
    """The repository this package runs from (an editable install or ``PYTHONPATH``), or
    ``None`` for a wheel install: then no git command may run in a parent folder that is
    someone else's repository."""
    if (_PACKAGE / "pyproject.toml").is_file() and (_PACKAGE / "train" / "locations.py").is_file():
        return _PACKAGE
    return None
