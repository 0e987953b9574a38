"""The layers import only downwards, and the old module paths still import, with a warning.

Layers, lowest first (DESIGN.md "The house"; data flows robot -> scenes -> envs -> data ->
learners -> studies -> benchmarks/CLI/replay):

====  =========  ==========================================================================
0     base       ``canny_twin`` (the package ``__init__``), ``gl``, ``provenance``, ``atomic``,
                 ``checks``, ``workers``, ``backends``, ``model_store``, ``cli_args``,
                 ``_moved``: infrastructure every layer may use; they import nothing of the
                 package above the base (but ``__init__``'s registration, BY_DESIGN)
1     robot      ``canny_twin.robot``
2     scenes     ``canny_twin.scenes``
3     envs       ``canny_twin.envs`` (``envs/``)
4     data       ``canny_twin.data``
5     learners   ``canny_twin.learners`` (``learners/``): beyond the order, DESIGN.md's "pure
                 learners: they import no env, scene or study" (:data:`NOT_FROM`)
6     studies    ``canny_twin.studies``
7     top        ``canny_twin.replay``, ``cli``, ``reproduce``, ``dm_env_adapter``
====  =========  ==========================================================================

A module imports only modules of its own layer or a lower one. Every import counts: at module
level, inside functions (lazy), under ``TYPE_CHECKING``, relative ones, and
``importlib.import_module("<literal>")``; an ``import_module`` of a computed name is itself a
violation (nothing could check it). ``sys.path`` edits and loading files by path
(``spec_from_file_location``, ``runpy.run_path``, ``SourceFileLoader``) are violations anywhere
in ``canny_twin/``, ``envs/``, ``learners/`` and ``benchmarks/`` (the benchmarks, the top layer's
scripts, are walked for this rule only). Importing a path of 0.1.0 (``canny_twin._moved.MOVED``)
is a violation too.
"""

from __future__ import annotations

import ast
import importlib
import sys
import warnings
from dataclasses import dataclass
from pathlib import Path

import pytest

from canny_twin import _moved

REPO = Path(__file__).resolve().parents[1]

#: Import name -> folder (pyproject's package-dir mapping).
ROOTS = {
    "canny_twin": REPO / "canny_twin",
    "canny_twin.envs": REPO / "envs",
    "canny_twin.learners": REPO / "learners",
}
SCRIPTS = REPO / "benchmarks"  # walked for the sys.path / load-by-path rule only

LAYERS = ("base", "robot", "scenes", "envs", "data", "learners", "studies", "top")
_BASE = {"canny_twin", "canny_twin.gl", "canny_twin.provenance", "canny_twin.cli_args",
         "canny_twin._moved", "canny_twin.atomic", "canny_twin.checks",
         "canny_twin.workers", "canny_twin.backends", "canny_twin.model_store",
         "canny_twin.mobility_classes"}  # fmt: skip
_PREFIXES = {
    "canny_twin.robot": "robot",
    "canny_twin.scenes": "scenes",
    "canny_twin.envs": "envs",
    "canny_twin.data": "data",
    "canny_twin.learners": "learners",
    "canny_twin.studies": "studies",
    "canny_twin.replay": "top",
    "canny_twin.cli": "top",
    "canny_twin.reproduce": "top",
    "canny_twin.dm_env_adapter": "top",
}
#: Layers a layer must not import although they lie below it (DESIGN.md: pure learners).
NOT_FROM = {"learners": {"scenes", "envs"}}

#: Arrows that are part of the design, not violations: (file, imported module) -> why.
BY_DESIGN = {
    ("canny_twin/__init__.py", "canny_twin.envs"): (
        "`import canny_twin` registers the environment ids (DESIGN.md); envs/__init__.py "
        "registers them by entry-point strings and imports no environment module"
    ),
}

#: Known violations that later parts of issue 13 remove: (file, what) -> what removes it.
#: ``what`` is the imported module, or "sys.path", "load by path", "dynamic import".
ALLOWED = {
    ("canny_twin/_moved.py", "dynamic import"): (
        "the one-release alias finder imports the new path of an old one: removed with the "
        "aliases in the next release"
    ),
}


@dataclass(frozen=True)
class Violation:
    file: str  # relative to the walked tree's root
    line: int
    what: str  # imported module, "sys.path", "load by path", "dynamic import"
    arrow: str  # "envs -> studies", or what was done

    def __str__(self) -> str:
        return f"{self.file}:{self.line}: {self.arrow}"


def layer_of(module: str) -> str | None:
    """The layer of a module of the package; None for a module no layer claims."""
    if module in _BASE:
        return "base"
    for prefix, layer in sorted(_PREFIXES.items(), key=lambda kv: -len(kv[0])):
        if module == prefix or module.startswith(prefix + "."):
            return layer
    return None


def _modules(roots: dict[str, Path]) -> dict[str, Path]:
    """Module name -> file of every module under the roots."""
    out: dict[str, Path] = {}
    for name, root in roots.items():
        for path in sorted(root.rglob("*.py")):
            rel = path.relative_to(root)
            parts = list(rel.with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            out[".".join([name, *parts])] = path
    return out


def _package(module: str, path: Path) -> str:
    return module if path.name == "__init__.py" else module.rpartition(".")[0]


def _targets(node: ast.AST, module: str, path: Path, known: set[str]) -> list[str]:
    """The package modules one import node imports (resolved; attributes map to modules)."""
    if isinstance(node, ast.Import):
        return [a.name for a in node.names]
    if isinstance(node, ast.ImportFrom):
        if node.level:
            base = _package(module, path).split(".")
            base = base[: len(base) - node.level + 1]
            src = ".".join([*base, node.module] if node.module else base)
        else:
            src = node.module or ""
        out = []
        for a in node.names:
            sub = f"{src}.{a.name}"
            out.append(sub if sub in known or sub in _moved.MOVED else src)
        return out
    return []


def _literal_import_module(node: ast.Call) -> str | None | bool:
    """``importlib.import_module("x")`` -> "x"; with a computed name -> True; else None."""
    f = node.func
    name = f.attr if isinstance(f, ast.Attribute) else f.id if isinstance(f, ast.Name) else ""
    if name not in ("import_module", "__import__"):
        return None
    if node.args and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str):
        return node.args[0].value
    return True


def _is_sys_path_edit(node: ast.AST) -> bool:
    def is_sys_path(n: ast.AST) -> bool:
        return (
            isinstance(n, ast.Attribute)
            and n.attr == "path"
            and isinstance(n.value, ast.Name)
            and n.value.id == "sys"
        )

    if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute):
        return is_sys_path(node.func.value) and node.func.attr in (
            "insert", "append", "extend", "remove", "pop", "clear",
        )  # fmt: skip
    if isinstance(node, ast.Assign | ast.AugAssign):
        targets = node.targets if isinstance(node, ast.Assign) else [node.target]
        return any(is_sys_path(t) for t in targets)
    return False


_LOAD_BY_PATH = {"spec_from_file_location", "run_path", "SourceFileLoader"}


def _names(node: ast.AST) -> str | None:
    if isinstance(node, ast.Attribute):
        return node.attr
    if isinstance(node, ast.Name):
        return node.id
    if isinstance(node, ast.alias):
        return node.name.rpartition(".")[2]
    return None


def check(roots: dict[str, Path], scripts: Path | None = None) -> list[Violation]:
    """Every violation of the layer rule under ``roots`` (and of the path rules in
    ``scripts``), in file and line order."""
    modules = _modules(roots)
    known = set(modules)
    top = min(roots.values(), key=lambda p: len(p.parts)).parent  # paths are reported from here
    found: list[Violation] = []
    files: list[tuple[str | None, Path]] = list(modules.items())
    if scripts is not None:
        files += [(None, p) for p in sorted(scripts.rglob("*.py"))]
    for module, path in files:
        rel = path.relative_to(top).as_posix()
        tree = ast.parse(path.read_text(), filename=str(path))
        here = layer_of(module) if module else None
        if module and here is None:
            found.append(Violation(rel, 1, module, f"{module} belongs to no layer"))
        for node in ast.walk(tree):
            line = getattr(node, "lineno", 1)
            if _is_sys_path_edit(node):
                found.append(Violation(rel, line, "sys.path", "edits sys.path"))
            if _names(node) in _LOAD_BY_PATH:
                found.append(Violation(rel, line, "load by path", "loads a file by path"))
            if module is None:
                continue
            targets = _targets(node, module, path, known)
            if isinstance(node, ast.Call):
                lit = _literal_import_module(node)
                if lit is True:
                    found.append(Violation(rel, line, "dynamic import", "imports a computed name"))
                elif isinstance(lit, str):
                    targets = [lit]
            for target in targets:
                if target in _moved.MOVED:
                    found.append(Violation(rel, line, target, f"imports the old path {target}"))
                    continue
                there = layer_of(target)
                if there is None:  # not the package's (numpy, ...)
                    continue
                upward = LAYERS.index(there) > LAYERS.index(here)
                if upward or there in NOT_FROM.get(here, ()):
                    found.append(Violation(rel, line, target, f"{here} -> {there} ({target})"))
    found = list(dict.fromkeys(found))
    return sorted(found, key=lambda v: (v.file, v.line, v.what))


def _report(violations: list[Violation]) -> str:
    return "\n".join(str(v) for v in violations)


def test_no_import_runs_against_the_layers() -> None:
    found = [v for v in check(ROOTS, SCRIPTS) if (v.file, v.what) not in BY_DESIGN]
    new = [v for v in found if (v.file, v.what) not in ALLOWED]
    assert not new, "imports against the layers (see tests/test_layers.py):\n" + _report(new)
    stale = set(ALLOWED) - {(v.file, v.what) for v in found}
    assert not stale, f"allowlisted violations that are gone (remove them from ALLOWED): {stale}"


def test_every_module_belongs_to_a_layer() -> None:
    unclaimed = [m for m in _modules(ROOTS) if layer_of(m) is None]
    assert not unclaimed


# --- the checker itself, on a synthetic tree ---------------------------------------------------
def _tree(tmp: Path, files: dict[str, str]) -> dict[str, Path]:
    for rel, text in files.items():
        p = tmp / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)
    return {"canny_twin": tmp / "canny_twin", "canny_twin.envs": tmp / "envs",
            "canny_twin.learners": tmp / "learners"}  # fmt: skip


def test_the_checker_finds_every_kind_of_upward_import(tmp_path: Path) -> None:
    roots = _tree(
        tmp_path,
        {
            "canny_twin/__init__.py": "",
            "canny_twin/gl.py": "import os\n",
            "canny_twin/robot/__init__.py": "",
            "canny_twin/robot/twin.py": "from canny_twin import gl\nimport numpy\n",
            "canny_twin/robot/bad.py": (
                "import importlib\n"
                "def f():\n"
                "    from canny_twin.studies import social  # lazy\n"
                "    return importlib.import_module('canny_twin.envs.push')\n"
                "def g(name):\n"
                "    return importlib.import_module(name)\n"
            ),
            "canny_twin/scenes/__init__.py": "",
            "canny_twin/scenes/rel.py": "from ..data import force_data\nfrom . import rel\n",
            "canny_twin/scenes/old.py": "from canny_twin import twin\n",
            "canny_twin/data/__init__.py": "",
            "canny_twin/data/force_data.py": "from canny_twin.envs import push\n",
            "canny_twin/studies/__init__.py": "",
            "canny_twin/studies/social.py": "from canny_twin.learners import irl\n",
            "canny_twin/stray.py": "",
            "envs/__init__.py": "",
            "envs/push.py": (
                "import sys\nsys.path.insert(0, '.')\n"
                "from canny_twin.robot.twin import X\nfrom canny_twin.studies.social import Y\n"
            ),
            "learners/__init__.py": "",
            "learners/irl.py": (
                "from canny_twin.data import force_data\nfrom canny_twin.envs import push\n"
                "import importlib.util\nimportlib.util.spec_from_file_location('b', 'b.py')\n"
            ),
        },
    )
    got = _report(check(roots))
    assert got.splitlines() == [
        "canny_twin/robot/bad.py:3: robot -> studies (canny_twin.studies.social)",
        "canny_twin/robot/bad.py:4: robot -> envs (canny_twin.envs.push)",
        "canny_twin/robot/bad.py:6: imports a computed name",
        "canny_twin/scenes/old.py:1: imports the old path canny_twin.twin",
        "canny_twin/scenes/rel.py:1: scenes -> data (canny_twin.data.force_data)",
        "canny_twin/stray.py:1: canny_twin.stray belongs to no layer",
        "envs/push.py:2: edits sys.path",
        "envs/push.py:4: envs -> studies (canny_twin.studies.social)",
        "learners/irl.py:2: learners -> envs (canny_twin.envs.push)",
        "learners/irl.py:4: loads a file by path",
    ]


# --- the paths of 0.1.0 still import, with a warning naming the new one ------------------------
@pytest.mark.parametrize("old", sorted(_moved.MOVED))
def test_old_module_paths_import_and_warn(old: str) -> None:
    sys.modules.pop(old, None)
    new = _moved.MOVED[old]
    with pytest.warns(DeprecationWarning, match=f"{old} moved to {new[0]}"):
        module = importlib.import_module(old)
    if len(new) == 1:
        assert module is importlib.import_module(new[0])
    else:
        for name in new:
            public = [k for k in vars(importlib.import_module(name)) if not k.startswith("_")]
            assert all(hasattr(module, k) for k in public)


def test_readme_examples_on_the_old_paths_still_work() -> None:
    for old in ("canny_twin.twin", "canny_twin.floors"):
        sys.modules.pop(old, None)
    with pytest.warns(DeprecationWarning, match="canny_twin.robot.twin"):
        from canny_twin.twin import CannyTwin
    from canny_twin.robot import twin

    assert CannyTwin is twin.CannyTwin
    with pytest.warns(DeprecationWarning, match="canny_twin.replay.recorder.ReplayRecorder"):
        from canny_twin.replay import ReplayRecorder
    from canny_twin.replay import recorder

    assert ReplayRecorder is recorder.ReplayRecorder
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        from canny_twin.replay import force  # a submodule of the package: no warning

    assert force.__name__ == "canny_twin.replay.force"
