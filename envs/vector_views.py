"""Read-only views of a ``TwoLinkWallVectorEnv``'s rows: its generators, plants, tasks and
clock, and the hooks composing envs (the residual vector env) step the arms through.

A mixin of ``envs.vector.TwoLinkWallVectorEnv``, which owns the row arrays these read.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from forcetrack.envs.config import P_NOISE, PlantParams
from forcetrack.envs.task import Task
from forcetrack.envs.vector_kernel import ArmBatch

__all__ = ["VectorRowViews"]


class VectorRowViews:
    """Introspection of the vector env's sub-envs (defined on ``TwoLinkWallVectorEnv``'s rows)."""

    @property
    def np_random(self) -> tuple[np.random.Generator, ...]:
        """Each sub-env's generator (made now if it was not yet), as ``SyncVectorEnv``'s."""
        return tuple(self._rng(i) for i in range(self.num_envs))

    @property
    def np_random_seed(self) -> tuple[int, ...]:
        """Each sub-env's seed (as ``SyncVectorEnv``'s: a random one where none was given)."""
        for i in range(self.num_envs):
            self._rng(i)
        return tuple(self._seeds)  # type: ignore[arg-type]

    def arm_batch(self) -> ArmBatch:
        """The per-row plant arrays (views) for kernels that step the arms themselves."""
        return self._arm

    def reset_rows(self, mask: np.ndarray, options: dict[str, Any]) -> dict[str, Any]:
        """``reset(options={"reset_mask": mask, **options})`` without seeds, for a composing env
        whose per-env option lists hold placeholders in the rows it does not reset: only the
        masked rows' values are checked (``reset`` checks every row's, ~0.3 ms per row). Returns
        the reset's info."""
        return self._reset(None, {**options, "reset_mask": mask}, check_all=False)[1]

    def refill_noise(self, rows: np.ndarray) -> None:
        """Draw a fresh noise block for each of ``rows`` (a bool mask) that has used its own."""
        if self._noise.allocated:
            self._noise.refill(rows, self._plant[:, P_NOISE], self._rng)

    @property
    def python_task_rows(self) -> np.ndarray:
        """Rows whose task has no numba kernel (``CallableTask``): Python writes their reference."""
        return self._python_task_rows

    def step_info(
        self, status: np.ndarray | None = None, mask: np.ndarray | None = None
    ) -> dict[str, Any]:
        """The info dict of the current state (as ``step`` returns it), for composing envs;
        ``mask``: only these rows gave an info (a masked reset's layout: zeros elsewhere)."""
        return self._info(mask, status)

    @property
    def time(self) -> np.ndarray:
        """Simulation time of each sub-env's current state (s)."""
        return self._step_index * self.dt

    @property
    def substeps(self) -> np.ndarray:
        """RK4 substeps per control step of each sub-env's episode (auto: from its wall)."""
        return self._substeps.copy()

    @property
    def plant_parameters(self) -> np.ndarray:
        """A copy of the true plant of each sub-env's episode, one ``P_*`` row per sub-env."""
        return self._plant.copy()

    def plants(self) -> list[PlantParams]:
        """The true plant of each sub-env's current episode."""
        return [PlantParams.from_array(p) for p in self._plant]

    @property
    def tasks(self) -> tuple[Task, ...]:
        """The task of each sub-env's current episode."""
        return tuple(self._tasks)
