"""Residual RL on the classical controllers: the agent rescales the outer loop's gains.

What lives here, one concern a module:

- ``action``: the agent's action a ∈ [−1, 1]⁵ and its map to gain factors (the gain box);
- ``observation``: the agent's features, defined once as njit functions on a per-row record;
- ``controller``: the schedule — when the agent acts (agent period, scope) — around one
  classical controller;
- ``kernel``: the batched numba kernel (arm + controller + features + failure monitor, N rows);
- ``env`` / ``vector_env``: ``forcetrack/TwoLinkWallResidual-v0``, single and native vector;
- ``agent``: ``ResidualANNPFTICPolicy``, a trained agent on top of its controller, as a policy
  object for the jobs.
- ``forward``: a saved agent's network as a deterministic float64 pass (numba, fixed summation
  order): the same actions on every machine, for validation and test scoring;
- ``batch_policy``: ``ResidualBatchPolicy``, one agent on a batch of plain-env rows (a whole
  scenario set scored in one vector run).

Imports: ``envs`` and the classical controllers of ``policies`` only — never ``train``, and
nothing in the rest of ``policies`` imports this package (``tests/test_layers.py``). The envs
are registered here (``register_envs``), by entry-point strings.
"""

from __future__ import annotations

RESIDUAL_ENV_ID = "forcetrack/TwoLinkWallResidual-v0"


def register_envs() -> None:
    """Register ``forcetrack/TwoLinkWallResidual-v0`` (single and native vector); idempotent.

    What importing this package does, so ``import forcetrack.policies.residual``,
    ``gym.register_envs(forcetrack.policies.residual)`` and
    ``gym.make("forcetrack.policies.residual:forcetrack/TwoLinkWallResidual-v0")`` all register it.
    Entry points are strings: registering imports none of the env's modules. The env truncates
    itself at 10 s, so no ``TimeLimit`` is needed.
    """
    from gymnasium.envs.registration import register, registry

    if RESIDUAL_ENV_ID not in registry:
        register(
            id=RESIDUAL_ENV_ID,
            entry_point="forcetrack.policies.residual.env:TwoLinkWallResidualEnv",
            vector_entry_point="forcetrack.policies.residual.vector_env:TwoLinkWallResidualVectorEnv",
        )


register_envs()
