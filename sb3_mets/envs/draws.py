"""Each env copy's seeded random stream: a fixed number of uniform values per step, drawn in chunks.

A copy draws the same number of values at every step, whatever happens in it, so that its trajectory
depends only on its seed and its actions, whatever the batch around it (the native VecEnv and the
SuperSuit path then match step for step).
"""

from __future__ import annotations

import numpy as np

__all__ = ["StepDraws"]


class StepDraws:
    """The generators of ``n_copies`` copies, and their ``per_step`` uniform values of every step.

    One ``random`` call per copy and step would be a large share of a many-copy step (docs/PERFORMANCE.md),
    so each copy draws up to ``max_chunk`` steps' values at once: the same stream as step-by-step calls (a double takes one
    64-bit output of the generator), hence the same values. :meth:`rewind` (called by a reset) steps a
    generator back over the unused rest of its chunk, so that the layout of the next episode comes from the
    same place in the stream as if each step had drawn its own values. A generator that cannot be stepped
    back (a test's fixed draws: anything with ``random(out=...)``) is asked step by step.
    """

    def __init__(self, n_copies: int, per_step: int, max_chunk: int) -> None:
        self.n_copies, self.per_step = n_copies, per_step
        self.chunk_steps = K = max(1, min(max_chunk, 64))
        self._chunk = np.empty((n_copies, K, per_step))
        self._pos = np.full(n_copies, K, dtype=np.intp)  # next step's row of each copy's chunk; K: none drawn
        self._copies = np.arange(n_copies)
        self.generators = [np.random.default_rng() for _ in range(n_copies)]

    @property
    def generators(self) -> list:
        """The copies' generators (``np.random.Generator``, or a test's stand-in with ``random(out=...)``)."""
        return self._generators

    @generators.setter
    def generators(self, generators: list) -> None:
        self._generators = list(generators)
        self._pos[:] = self.chunk_steps
        self._chunked = all(isinstance(g, np.random.Generator) and hasattr(g.bit_generator, "advance") for g in generators)

    def seed(self, seeds) -> None:
        """Fresh generators. ``seeds``: one int (copy i gets ``seed + i``), one per copy, or None (fresh entropy)."""
        if seeds is None or isinstance(seeds, (int, np.integer)):
            base = None if seeds is None else int(seeds)
            seeds = [None if base is None else base + i for i in range(self.n_copies)]
        if len(seeds) != self.n_copies:
            raise ValueError(f"seed: got {len(seeds)} seeds for {self.n_copies} copies; allowed: one int or one per copy.")
        self.generators = [np.random.default_rng(s) for s in seeds]

    def next(self) -> np.ndarray:
        """This step's values, (n_copies, per_step), uniform in [0, 1)."""
        if not self._chunked:
            draws = np.empty((self.n_copies, self.per_step))
            for i, g in enumerate(self._generators):
                g.random(out=draws[i])
            return draws
        pos, K = self._pos, self.chunk_steps
        aligned = self.n_copies == 1 or (pos == pos[0]).all()  # copies reset together, as in the native VecEnv
        if pos[0] >= K or not aligned:
            for i in np.flatnonzero(pos >= K):
                self._generators[i].random(out=self._chunk[i])
                pos[i] = 0
        draws = self._chunk[:, pos[0]] if aligned else self._chunk[self._copies, pos]  # aligned: a view
        pos += 1
        return draws

    def rewind(self, idx) -> None:
        """Put the generators of copies ``idx`` just after the values their steps used, dropping the rest of
        their chunks."""
        if not self._chunked:
            return
        K, pos = self.chunk_steps, self._pos
        for i in idx:
            if pos[i] < K:  # PCG64 steps backwards as well as forwards
                bits = self._generators[i].bit_generator
                before = bits.state
                bits.advance(-int(K - pos[i]) * self.per_step)
                if "has_uint32" in before:  # advance() drops the buffered 32-bit half, which doubles never use
                    state = bits.state
                    state["has_uint32"], state["uinteger"] = before["has_uint32"], before["uinteger"]
                    bits.state = state
            pos[i] = K
