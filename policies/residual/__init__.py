"""Residual RL on the classical controllers: the agent rescales the outer loop's gains.

What lives here, one concern a module:

- ``action``: the agent's action a ∈ [−1, 1]⁵ and its map to gain factors (the gain box);
- ``observation``: the agent's features, defined once as njit functions on a per-row record;
- ``controller``: the schedule — when the agent acts (agent period, scope) — around one
  classical controller;
- ``kernel``: the batched numba kernel (arm + controller + features + failure monitor, N rows);
- ``env`` / ``vector_env``: ``TwoLinkWallResidual-v0``, single and native vector;
- ``agent``: ``ResidualANNPFTICPolicy``, a trained agent on top of its controller, as a policy
  object for the jobs.

Imports: ``envs`` and the classical controllers of ``policies`` only — never ``train``, and
nothing in the rest of ``policies`` imports this package (``tests/test_layers.py``). The envs
are registered by entry-point strings, so ``import envs`` does not import this package.
"""
