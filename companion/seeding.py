"""The one place a random generator is made: from the user's seed, or from fresh OS entropy."""

from __future__ import annotations

import numpy as np


def make_rng(seed: int | None) -> tuple[np.random.Generator, int]:
    """The generator and the seed that reproduces it (printed and logged, so any run can be replayed)."""
    if seed is None:
        seed = int(np.random.SeedSequence().entropy % (2**63))
    return np.random.default_rng(seed), seed
