"""The seeding helper and the thread setting for the learners that train with torch."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
import torch


@contextmanager
def torch_threads(n: int) -> Iterator[None]:
    """Torch's intra-op threads set to ``n`` in the block and restored after it: a shard that
    trains on one thread gives the same figures wherever it runs, and leaves the process as it
    found it when it runs in the driver."""
    before = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def seed_everything(seed: int) -> None:
    """Seed torch's global generator (weight initialisation, dropout) and numpy's legacy one,
    so a training run depends on its config's seed alone and not on what ran before it. Data
    order comes from the learner's own generator, seeded from the same number."""
    torch.manual_seed(seed)
    np.random.seed(seed)  # noqa: NPY002 (the legacy generator, for libraries that still use it)
