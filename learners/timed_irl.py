"""Maximum-Entropy IRL with time in the state: passing people who walk (issue 17 item 4; thesis
Sec. 5.5.5 and 5.6 name "reasoning about the proximity to people with respect to time" as the
next step).

The static learner (:mod:`canny_twin.learners.maxent_irl`) has states ``(i, j)``: a person who
walks is then nowhere in particular, and the robot cannot learn to wait for them. Here a state is
``(i, j, t)`` with time steps of :data:`DT` (one 0.1 m cell at the path follower's 0.4 m/s), the
actions are the eight moves plus **waiting** (:data:`ACTIONS`), and the people are where they are
at step ``t`` (the recorded truth for a demonstration, a prediction when planning). The reward is
the published one with the people's positions taken at the state's time, plus a cost per step
of time (``tau``: without it waiting would be free wherever no one is near):

    r(s, a, t) = c |a|  +  tau  +  A sum_p exp(-d_p(s, t)^2 / (2 w^2))  +  0.01 k d_n(s)^2

theta = (c, A, w, k, tau) in the public code's cell units (:data:`PARAM_NAMES`). The MDP is
finite-horizon: soft values by backward induction from the horizon (only the goal has a value
there, so every path reaches the goal in time), the visitation forward from the start, and the
goal absorbing. The gradient (Eq. 5.12-5.13) and the optimiser (Adam with the published
settings, :class:`~canny_twin.learners.maxent_irl.AdamAscent`) are the static learner's; c, A, k
and tau are clamped <= 0 and w >= 0.

Grids are cropped to the free cells' bounding box, which holds every state a path can visit.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from canny_twin.learners import grid_mdp
from canny_twin.learners import maxent_irl as mi
from canny_twin.learners.grid_mdp import Cell

#: Seconds per time step: one 0.1 m cell at the path follower's 0.4 m/s (scenes.navigation).
DT = 0.25
#: The eight moves of the static MDP and waiting in place (last).
ACTIONS = np.vstack([grid_mdp.ACTIONS, [[0, 0]]])
STEP_LENGTHS = np.r_[grid_mdp.STEP_LENGTHS, 0.0]
WAIT = len(ACTIONS) - 1
PARAM_NAMES = ("c", "A", "w", "k", "tau")
#: Start of the optimisation: the published (c, A, w, k) and a time cost of a fifth of a cell's
#: step cost (an assumption; the learner moves it).
INIT = (*mi.PUBLISHED_INIT, -1.0)
_UPPER = np.array([True, True, False, True, True])  # c, A, k, tau <= 0; w >= 0


@dataclass(frozen=True)
class TimedDemo:
    """A demonstration in space and time: the robot's cell at every step (start first, goal
    last, at most one cell per index per step) and every person's position in cells at the same
    steps (float, shape (L, P, 2))."""

    path: np.ndarray
    people: np.ndarray


@dataclass(frozen=True)
class _Crop:
    """The free cells' bounding box: offset and the cropped free grid."""

    offset: np.ndarray
    free: np.ndarray

    @staticmethod
    def of(free: np.ndarray) -> _Crop:
        ii, jj = np.nonzero(free)
        if len(ii) == 0:
            raise ValueError("the grid has no free cell")
        lo = np.array([ii.min(), jj.min()])
        return _Crop(lo, free[ii.min() : ii.max() + 1, jj.min() : jj.max() + 1])

    def cell(self, cell: Sequence[int]) -> Cell:
        c = np.asarray(cell) - self.offset
        return int(c[0]), int(c[1])


@dataclass(frozen=True)
class _Scene:
    """What does not depend on theta for one (start, goal, people trajectory), over the free
    cells of the cropped grid as a flat state index (the successor table holds the moves)."""

    crop: _Crop
    cells: np.ndarray  # (n, 2) free cells of the crop
    index: np.ndarray  # (X, Y) state of each crop cell, -1 where blocked
    succ: np.ndarray  # (n, 9) successor state per action, n (a sink) off the free cells
    start: int
    goal: int
    dist2: np.ndarray  # (H + 1, P, n) squared distance in cells to each person at each step
    nominal_dist2: np.ndarray  # (n,)

    @property
    def horizon(self) -> int:
        return self.dist2.shape[0] - 1

    def state(self, cell: Sequence[int]) -> int:
        """State of a full-grid cell; ValueError where it is not free."""
        return _state(self.crop, self.index, cell)


def _state(crop: _Crop, index: np.ndarray, cell: Sequence[int]) -> int:
    """State of a full-grid cell in the crop's state index; ValueError where it is not free."""
    c = np.asarray(cell) - crop.offset
    shape = index.shape
    if not (0 <= c[0] < shape[0] and 0 <= c[1] < shape[1]) or index[c[0], c[1]] < 0:
        raise ValueError(f"cell {tuple(int(x) for x in cell)} is not a free cell")
    return int(index[c[0], c[1]])


def _scene(free: np.ndarray, start: Cell, goal: Cell, people: np.ndarray) -> _Scene:
    crop = _Crop.of(np.asarray(free, bool))
    cells = np.argwhere(crop.free)
    index = np.full(crop.free.shape, -1, dtype=np.int64)
    index[cells[:, 0], cells[:, 1]] = np.arange(len(cells))
    n = len(cells)
    nxt = cells[:, None, :] + ACTIONS[None]
    inside = (
        (nxt >= 0).all(axis=2)
        & (nxt[..., 0] < crop.free.shape[0])
        & (nxt[..., 1] < crop.free.shape[1])
    )
    succ = np.full((n, len(ACTIONS)), n, dtype=np.int64)
    succ[inside] = index[nxt[inside][:, 0], nxt[inside][:, 1]]
    succ[succ < 0] = n
    start_s, goal_s = _state(crop, index, start), _state(crop, index, goal)
    nominal = grid_mdp.nominal_path_cells(
        free=crop.free, start=crop.cell(start), goal=crop.cell(goal)
    )
    people = np.asarray(people, float)
    if people.ndim != 3 or people.shape[2] != 2 or not np.isfinite(people).all():
        raise ValueError(f"people must be finite (steps, P, 2) cells, got {people.shape}")
    pc = people - crop.offset
    d2 = ((cells[None, None] - pc[:, :, None, :]) ** 2).sum(axis=-1)
    nd2 = grid_mdp.octile_distance_to_set(nominal)[cells[:, 0], cells[:, 1]] ** 2
    return _Scene(crop, cells, index, succ, start_s, goal_s, d2, nd2)


def _gauss(theta: np.ndarray, d2: np.ndarray) -> np.ndarray:
    w = theta[2]
    if w > 0:
        return np.exp(-d2 / (2.0 * w * w))
    return (d2 == 0).astype(float)


@dataclass(frozen=True)
class TimedSolution:
    """Soft values (H + 1, n) and policy (H, n, 9) of one scene, and the per-step Gaussians
    of the personal-space term (H + 1, P, n)."""

    values: np.ndarray
    policy: np.ndarray
    gauss: np.ndarray
    scene: _Scene


def solve(theta: Sequence[float], scene: _Scene, *, soft: bool = True) -> TimedSolution:
    """Backward induction of the soft Bellman backup over the scene's horizon (``soft=False``:
    the hard one, whose policy puts all probability on the best action, first on ties)."""
    theta = np.asarray(theta, float)
    c, a_amp, _, k, tau = theta
    n, goal, horizon = len(scene.cells), scene.goal, scene.horizon
    values = np.full((horizon + 1, n + 1), -np.inf)  # the last entry is the sink
    values[horizon, goal] = 0.0
    policy = np.zeros((horizon, n, len(ACTIONS)))
    gauss = _gauss(theta, scene.dist2)
    state_r = a_amp * gauss.sum(axis=1) + mi.DEVIATION_SCALE * k * scene.nominal_dist2
    action_r = c * STEP_LENGTHS + tau
    for t in range(horizon - 1, -1, -1):
        q = values[t + 1][scene.succ]
        q += state_r[t][:, None] + action_r
        if not soft:
            best = np.argmax(q, axis=1)
            values[t, :n] = q[np.arange(n), best]
            policy[t, np.arange(n), best] = np.isfinite(values[t, :n])
            values[t, goal] = 0.0
            policy[t, goal] = 0.0
            continue
        m = q.max(axis=1)
        m[~np.isfinite(m)] = 0.0  # no successor with a value: exp(-inf) = 0 below
        q -= m[:, None]
        np.exp(q, out=policy[t])
        total = policy[t].sum(axis=1)
        with np.errstate(divide="ignore"):
            values[t, :n] = np.log(total) + m
        total[total == 0.0] = 1.0
        policy[t] /= total[:, None]
        values[t, goal] = 0.0  # absorbing: a path that reached the goal has ended
        policy[t, goal] = 0.0
    return TimedSolution(values[:, :n], policy, gauss, scene)


def _derivs(theta: np.ndarray, sol: TimedSolution, t: int) -> np.ndarray:
    """Per-state derivatives of the state reward at step t wrt (A, w, k): shape (3, n)."""
    scene = sol.scene
    gauss, d2 = sol.gauss[t], scene.dist2[t]
    d_a = gauss.sum(axis=0)
    w = theta[2]
    d_w = theta[1] * (gauss * d2).sum(axis=0) / w**3 if w > 0 else np.zeros_like(d_a)
    return np.stack([d_a, d_w, mi.DEVIATION_SCALE * scene.nominal_dist2])


def _evaluate(theta: np.ndarray, scene: _Scene, states: np.ndarray, actions: np.ndarray
              ) -> tuple[float, np.ndarray]:  # fmt: skip
    """Log-likelihood of one demonstration (its states and actions per step) and its gradient."""
    sol = solve(theta, scene)
    if not np.isfinite(sol.values[0, scene.start]):
        raise ValueError(f"the goal cannot be reached from the start within {scene.horizon} steps")
    n = len(scene.cells)
    grad = np.zeros(5)
    steps = np.arange(len(states))
    pa = sol.policy[steps, states, actions]
    ll = float(np.log(pa[pa > 0]).sum())  # as the static learner: skip p = 0
    grad[0] += STEP_LENGTHS[actions].sum()
    grad[4] += len(states)
    # the demonstration's state-reward derivatives, at its own states only
    gauss, d2 = sol.gauss[steps, :, states], scene.dist2[steps, :, states]  # (L, P)
    w = theta[2]
    grad[1] += gauss.sum()
    grad[2] += theta[1] * (gauss * d2).sum() / w**3 if w > 0 else 0.0
    grad[3] += mi.DEVIATION_SCALE * scene.nominal_dist2[states].sum()
    visit = np.zeros(n)
    visit[scene.start] = 1.0
    for t in range(scene.horizon):
        visit[scene.goal] = 0.0  # absorbed mass takes no more steps
        if visit.sum() < 1e-9:
            break
        pol = sol.policy[t]
        grad[0] -= float(visit @ (pol @ STEP_LENGTHS))
        grad[4] -= float(visit.sum())
        grad[1:4] -= _derivs(theta, sol, t) @ visit
        moved = visit[:, None] * pol
        visit = np.bincount(scene.succ.ravel(), weights=moved.ravel(), minlength=n + 1)[:n]
    return ll, grad


def _action_index(step: np.ndarray) -> int:
    hits = np.flatnonzero((np.asarray(step) == ACTIONS).all(axis=1))
    if len(hits) == 0:
        raise ValueError(f"a timed demonstration step {tuple(step)} moves more than one cell")
    return int(hits[0])


def validate(demo: TimedDemo, *, free: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A demonstration's cells (int) and people (float) checked against the grid."""
    path = np.asarray(demo.path)
    people = np.asarray(demo.people, float)
    if path.ndim != 2 or path.shape[1] != 2 or len(path) < 2:
        raise ValueError(f"a timed demonstration path must be (L >= 2, 2) cells, got {path.shape}")
    if not np.all(path == np.round(path)):
        raise ValueError("timed demonstration cells must be integer indices")
    path = path.astype(np.int64)
    if people.ndim != 3 or people.shape[0] < len(path) or people.shape[2] != 2:
        raise ValueError(f"people must be (steps >= {len(path)}, P, 2) cells, got {people.shape}")
    off = (path < 0).any(axis=1) | (path[:, 0] >= free.shape[0]) | (path[:, 1] >= free.shape[1])
    if off.any() or not free[path[:, 0], path[:, 1]].all():
        bad = path[
            np.flatnonzero(
                off
                | ~free[
                    np.clip(path[:, 0], 0, free.shape[0] - 1),
                    np.clip(path[:, 1], 0, free.shape[1] - 1),
                ]
            )[0]
        ]
        raise ValueError(f"timed demonstration cell {tuple(int(x) for x in bad)} is not free")
    for d in np.diff(path, axis=0):
        _action_index(d)
    if (path[:-1] == path[-1]).all(axis=1).any():
        raise ValueError("timed demonstration path visits its goal before its end")
    return path, people


@dataclass(frozen=True)
class TimedIRLResult:
    theta: np.ndarray  # (c, A, w, k, tau)
    iterations: int
    converged: bool
    log_likelihood: np.ndarray
    wall_s: float


def projected_gradient(theta: np.ndarray, gradient: np.ndarray) -> np.ndarray:
    """dL/dtheta without the components that push a clamped parameter further out of range."""
    g = np.asarray(gradient, float).copy()
    at_bound = np.asarray(theta, float) == 0.0
    g[at_bound & _UPPER & (g > 0)] = 0.0
    g[at_bound & ~_UPPER & (g < 0)] = 0.0
    return g


def clamp(theta: np.ndarray) -> np.ndarray:
    return np.where(_UPPER, np.minimum(theta, 0.0), np.maximum(theta, 0.0))


def timed_irl(
    *,
    free: np.ndarray,
    demos: Sequence[TimedDemo],
    horizon: int,
    init: Sequence[float] = INIT,
    config: mi.IRLConfig | None = None,
) -> TimedIRLResult:
    """Learn (c, A, w, k, tau) from timed demonstrations: Adam with the published settings and
    the projected stopping rule (as the twin's static study, ``studies.interaction``). Each
    demonstration is its own scene (its people walk their own way) over ``horizon`` steps."""
    t0 = time.perf_counter()
    config = config or mi.IRLConfig()
    free = np.asarray(free)
    if free.ndim != 2 or free.dtype != bool:
        raise ValueError(f"free must be a 2-D boolean grid, got {free.dtype} {free.shape}")
    if len(demos) == 0:
        raise ValueError("timed_irl needs at least one demonstration")
    theta = np.asarray(init, float)
    if theta.shape != (5,) or not np.isfinite(theta).all():
        raise ValueError(f"init must be five finite numbers {PARAM_NAMES}, got {init!r}")
    prepared = []
    for demo in demos:
        path, people = validate(demo, free=free)
        if len(path) - 1 > horizon:
            raise ValueError(f"a demonstration of {len(path) - 1} steps exceeds the horizon "
                             f"{horizon}")  # fmt: skip
        people = np.concatenate([people, np.repeat(people[-1:], horizon + 1, axis=0)])
        scene = _scene(free, tuple(path[0]), tuple(path[-1]), people[: horizon + 1])
        states = np.array([scene.state(c) for c in path[:-1]])
        actions = np.array([_action_index(d) for d in np.diff(path, axis=0)])
        prepared.append((scene, states, actions))
    adam = mi.AdamAscent(config, 5)
    lls, prev_ll, converged = [], -np.inf, False
    for step in range(config.max_iterations):
        ll, grad = 0.0, np.zeros(5)
        for scene, states, actions in prepared:
            l1, g1 = _evaluate(theta, scene, states, actions)
            ll, grad = ll + l1, grad + g1
        lls.append(ll)
        g = projected_gradient(theta, grad)
        if abs(ll - prev_ll) < config.ll_tol and np.max(np.abs(g)) < config.grad_tol:
            converged = True
            break
        theta = clamp(adam.step(theta, grad, step))
        prev_ll = ll
    return TimedIRLResult(theta, len(lls), converged, np.array(lls), time.perf_counter() - t0)


def plan(
    theta: Sequence[float],
    *,
    free: np.ndarray,
    start: Cell,
    goal: Cell,
    people: np.ndarray,
) -> np.ndarray:
    """The best space-time path under the learned reward from ``start`` at step 0 (hard backward
    induction: the policy's most likely path, not a step-by-step argmax of the soft policy, which
    can wander), with the people at ``people[t]`` (cells, (H + 1, P, 2): a prediction): the cells
    at every step until the goal, shape (L, 2) (a repeated cell is a wait)."""
    scene = _scene(free, start, goal, np.asarray(people, float))
    sol = solve(theta, scene, soft=False)
    state = scene.start
    if not np.isfinite(sol.values[0, state]):
        raise ValueError(f"the goal cannot be reached within {scene.horizon} steps")
    path = [state]
    for t in range(scene.horizon):
        if state == scene.goal:
            break
        state = int(scene.succ[state, int(np.argmax(sol.policy[t, state]))])
        path.append(state)
    return scene.cells[np.array(path)] + scene.crop.offset
