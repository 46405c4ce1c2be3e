"""Force-sensor noise: how both envs draw it, so a vector row and the single env agree bit for bit.

The single env draws ``NOISE_CHUNK`` (4096) rows of N(0, σ²) per (x, y) at a time from its
generator and throws the rest of a chunk away at a reset. The vector env draws per row in blocks
(``NoiseBlocks``): a Generator's normal stream does not depend on how it is chunked, so drawing
4096 rows as 16 blocks of ``NOISE_BLOCK`` (256) gives the same numbers with a buffer of
N × 256 × 2 floats instead of N × 4096 × 2 (1 GiB at N = 16384); batches of at most
``WHOLE_CHUNK_ROWS`` rows draw the whole chunk as one block. What matters is that a reset
discards the rest of the *virtual* 4096-row chunk, exactly as the single env throws its chunk
away (``NoiseBlocks.discard``).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

NOISE_CHUNK = 4096
# Composing kernels (``policies.residual.kernel``) pause a row when its block runs out.
NOISE_BLOCK = 256
assert NOISE_CHUNK % NOISE_BLOCK == 0
# Up to this many rows a block is the whole chunk (a buffer of at most 16 MiB): a residual row
# pauses for Python every 4096 control periods instead of every 256 (same numbers either way).
WHOLE_CHUNK_ROWS = 256


def block_rows(n: int) -> int:
    """Noise rows per block for a batch of ``n``: the whole chunk if small, else ``NOISE_BLOCK``."""
    return NOISE_CHUNK if n <= WHOLE_CHUNK_ROWS else NOISE_BLOCK


def draw_chunk(std: float, rng: np.random.Generator) -> np.ndarray:
    """The single env's next ``NOISE_CHUNK`` noise rows (x, y) of standard deviation ``std``."""
    return std * rng.standard_normal((NOISE_CHUNK, 2))


class NoiseBlocks:
    """The vector env's per-row noise: one block of ``block`` rows each (``block_rows``), and its
    cursor.

    ``buffer`` is a (1, 1, 2) dummy until a first noisy row appears (the kernels read it only for
    rows with σ > 0); ``allocate`` replaces it, so whoever bundled the old one must rebundle.
    """

    def __init__(self, n: int) -> None:
        self.block = block_rows(n)
        self.buffer = np.zeros((1, 1, 2))
        self.allocated = False
        self.index = np.zeros(n, dtype=np.int64)  # next unread row of each block
        self.chunk_drawn = np.zeros(n, dtype=np.int64)  # rows drawn of the virtual 4096 chunk

    def allocate(self) -> bool:
        """Allocate the (n, block, 2) buffer if not yet; True if it did (rebundle)."""
        if self.allocated:
            return False
        self.buffer = np.zeros((len(self.index), self.block, 2))
        self.allocated = True
        self.index[:] = self.block
        return True

    def discard(self, i: int, rng: np.random.Generator) -> None:
        """Draw the rest of row ``i``'s virtual 4096-row chunk (the single env drew it already)."""
        drawn = self.chunk_drawn[i]
        if 0 < drawn < NOISE_CHUNK:
            rng.standard_normal((NOISE_CHUNK - drawn, 2))
        self.chunk_drawn[i] = 0

    def discard_rows(self, rows: np.ndarray, rng_of: Callable[[int], np.random.Generator]) -> None:
        """``discard`` for every one of ``rows`` (a reset), then mark their chunks empty."""
        drawn = self.chunk_drawn[rows]
        for i in rows[(drawn > 0) & (drawn < NOISE_CHUNK)]:
            self.discard(i, rng_of(i))
        self.chunk_drawn[rows] = 0

    def draw(self, i: int, std: float, rng: np.random.Generator) -> None:
        """A fresh block for row ``i`` (σ = ``std``), its cursor at the start."""
        if self.chunk_drawn[i] >= NOISE_CHUNK:  # the single env would draw a new chunk now
            self.chunk_drawn[i] = 0
        self.buffer[i] = std * rng.standard_normal((self.block, 2))
        self.chunk_drawn[i] += self.block
        self.index[i] = 0

    def refill(
        self,
        rows: np.ndarray,
        stds: np.ndarray,
        rng_of: Callable[[int], np.random.Generator],
    ) -> None:
        """A fresh block for each of ``rows`` (a bool mask) that is noisy and used its own."""
        need = (self.index >= self.block) & (stds != 0.0) & rows
        if need.any():
            for i in np.flatnonzero(need):
                self.draw(i, stds[i], rng_of(i))
