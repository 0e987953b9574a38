"""One-release aliases of the module paths of 0.1.0, before the twin was split into layers.

``import canny_twin.twin``, ``from canny_twin.floors import Floor``, ``python -m
canny_twin.force_data`` and the like keep working for one release: a finder on ``sys.meta_path``
(installed by ``import canny_twin``) answers each old path in :data:`MOVED` with the module at
its new path (the same module object, so monkeypatching and ``isinstance`` hold) and emits a
``DeprecationWarning`` naming the new path. ``canny_twin.interaction`` was split into the scene
(:mod:`canny_twin.scenes.passing`) and the study (:mod:`canny_twin.studies.interaction`);
its alias holds the public names of both. ``canny_twin.replay`` is now the replay package; its
old names (``ReplayRecorder``, ...) are forwarded by :func:`forward_attributes`.

A base utility: imports nothing of the package at import time.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import importlib.util
import sys
import types
import warnings
from collections.abc import Callable, Iterable

_LAYERS = {
    "robot": "constants model mount floors geometry kinematics sensors twin",
    "scenes": "force_stick rooms mapping hallway people navigation",
    "data": "force_data collision_data passing_demos shipped",
}

#: Old module path -> the new path(s) whose names it holds.
MOVED: dict[str, tuple[str, ...]] = {
    **{
        f"canny_twin.{name}": (f"canny_twin.{layer}.{name}",)
        for layer, names in _LAYERS.items()
        for name in names.split()
    },
    "canny_twin.demo": ("canny_twin.replay.demo",),
    "canny_twin.force_replay": ("canny_twin.replay.force",),
    "canny_twin.collision_replay": ("canny_twin.replay.collision",),
    "canny_twin.push_replay": ("canny_twin.replay.push",),
    "canny_twin.interaction": ("canny_twin.scenes.passing", "canny_twin.studies.interaction"),
}


def _message(old: str, new: Iterable[str]) -> str:
    return (
        f"{old} moved to {' and '.join(new)}: import it from there "
        "(the old path is removed in the next release)"
    )


def _warn(old: str, new: Iterable[str]) -> None:
    # stacklevel 3: past this function and the import machinery's caller, to the importing line
    # (warnings skips the frames of importlib's bootstrap)
    warnings.warn(_message(old, new), DeprecationWarning, stacklevel=3)


class _AliasLoader(importlib.abc.Loader):
    def __init__(self, old: str, new: tuple[str, ...]) -> None:
        self.old, self.new = old, new

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> types.ModuleType:
        _warn(self.old, self.new)
        modules = [importlib.import_module(name) for name in self.new]
        if len(modules) == 1:
            return modules[0]
        merged = types.ModuleType(self.old, f"Deprecated alias of {' and '.join(self.new)}.")
        for module in modules:
            merged.__dict__.update({k: v for k, v in vars(module).items() if not k.startswith("_")})
        return merged

    def exec_module(self, module: types.ModuleType) -> None:
        """Nothing to run: the module was executed under its new path."""

    def get_code(self, fullname: str) -> types.CodeType | None:
        """``python -m <old path>`` runs the module at the new path."""
        _warn(self.old, self.new)
        new = self.new[-1]
        return importlib.util.find_spec(new).loader.get_code(new)


class _AliasFinder(importlib.abc.MetaPathFinder):
    def find_spec(self, fullname, path=None, target=None):  # noqa: ARG002 (finder protocol)
        new = MOVED.get(fullname)
        if new is None:
            return None
        return importlib.machinery.ModuleSpec(fullname, _AliasLoader(fullname, new))


def install() -> None:
    """Put the alias finder last on ``sys.meta_path`` (once): the real modules win."""
    if not any(isinstance(f, _AliasFinder) for f in sys.meta_path):
        sys.meta_path.append(_AliasFinder())


def forward_attributes(
    old: str, new: str, *, except_names: Iterable[str] = ()
) -> Callable[[str], object]:
    """A module ``__getattr__`` that answers the public names of module ``new`` (that the old
    module ``old`` had), with the deprecation warning; ``except_names`` (the package's own
    submodules) are left to the import system."""
    skip = frozenset(except_names)

    def __getattr__(name: str) -> object:
        if name.startswith("_") or name in skip:
            raise AttributeError(f"module {old!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(new), name, _MISSING)
        if value is _MISSING:
            raise AttributeError(f"module {old!r} has no attribute {name!r}")
        warnings.warn(
            _message(f"{old}.{name}", [f"{new}.{name}"]), DeprecationWarning, stacklevel=2
        )
        return value

    return __getattr__


_MISSING = object()
