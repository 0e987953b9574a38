"""Gymnasium environments of the Canny twin (imported as ``canny_twin.envs``).

Every environment derives from :class:`canny_twin.envs.base.CannyEnv` (also importable from here)
and overrides only its hooks. :func:`register_envs` puts the ids of :data:`REGISTRATIONS` into
Gymnasium's registry; ``import canny_twin`` calls it, so ``gym.make("CannyPush-v0")`` works after
that import and ``gym.make("canny_twin:CannyPush-v0")`` works alone. Entry points are strings,
so importing this package (and registering) imports neither MuJoCo nor the twin.

The ids are CannyForce-v0, CannyCollision-v0, CannyPush-v0 and CannyGuide-v0, each with its
``max_episode_steps`` in :data:`REGISTRATIONS` (the ``TimeLimit`` is where Canny episodes
truncate).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import gymnasium as gym

if TYPE_CHECKING:
    from canny_twin.envs.base import CannyEnv

__all__ = ["REGISTRATIONS", "CannyEnv", "EnvRegistration", "register_envs"]


@dataclass(frozen=True)
class EnvRegistration:
    """What :func:`gymnasium.register` needs for one Canny id."""

    id: str
    """Gymnasium id, ``Canny<Name>-v<version>``."""
    entry_point: str | Callable[..., gym.Env]
    """``"canny_twin.envs.<module>:<Class>"`` (a string keeps registration import-free)."""
    max_episode_steps: int
    """Steps of the ``TimeLimit`` wrapper (50 per second of simulated time)."""
    kwargs: dict[str, Any] = field(default_factory=dict)
    """Default constructor keywords; ``gym.make(id, **kw)`` overrides them."""


REGISTRATIONS: tuple[EnvRegistration, ...] = (
    # 2500 steps = 50 s, the length of a recording segment of the force datasets
    EnvRegistration("CannyForce-v0", "canny_twin.envs.force:CannyForceEnv", max_episode_steps=2500),
    # 750 steps = 15 s: a collision run ends at the first perceived collision
    EnvRegistration(
        "CannyCollision-v0", "canny_twin.envs.collision:CannyCollisionEnv", max_episode_steps=750
    ),
    # 2000 steps = 40 s: a passing run takes 16-20 s of simulated time
    EnvRegistration("CannyPush-v0", "canny_twin.envs.push:CannyPushEnv", max_episode_steps=2000),
    # 3000 steps = 60 s: guiding a follower 9 m at 0.2-0.5 m/s takes 20-45 s
    EnvRegistration("CannyGuide-v0", "canny_twin.envs.guide:CannyGuideEnv", max_episode_steps=3000),
)


def register_envs(registrations: Iterable[EnvRegistration] | None = None) -> list[str]:
    """Register the Canny ids (default :data:`REGISTRATIONS`) that Gymnasium does not yet know.

    Idempotent: ids already in the registry are left alone (no "overriding" warning when
    ``canny_twin`` is imported twice or by a ``module:id`` make). Returns the ids newly registered.
    """
    added = []
    for reg in REGISTRATIONS if registrations is None else registrations:
        if reg.id in gym.registry:
            continue
        gym.register(
            id=reg.id,
            entry_point=reg.entry_point,
            max_episode_steps=reg.max_episode_steps,
            kwargs=dict(reg.kwargs),
        )
        added.append(reg.id)
    return added


def __getattr__(name: str) -> Any:
    # Lazy, so ``import canny_twin`` (which registers) stays free of MuJoCo.
    if name == "CannyEnv":
        from canny_twin.envs.base import CannyEnv

        return CannyEnv
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
