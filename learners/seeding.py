"""One seeding helper for the learners that train with torch."""

from __future__ import annotations

import numpy as np
import torch


def seed_everything(seed: int) -> None:
    """Seed torch's global generator (weight initialisation, dropout) and numpy's legacy one,
    so a training run depends on its config's seed alone and not on what ran before it. Data
    order comes from the learner's own generator, seeded from the same number."""
    torch.manual_seed(seed)
    np.random.seed(seed)  # noqa: NPY002 (the legacy generator, for libraries that still use it)
