"""Deterministic 8-connected grid MDP of thesis Sec. 5.3-5.4 (Eq. 5.1-5.5, 5.14-5.17, 5.21-5.24).

States are the cells of a 2-D navigation grid indexed ``[i, j]`` (i along world x, j along world
y), actions the moves to the eight neighbours (:data:`ACTIONS`), transitions deterministic:
``s' = T(s, a) = s + a``. Rewards are state-action arrays ``r[i, j, a]``; ``-inf`` marks a
forbidden state-action (an obstacle, Eq. 5.18). The goal is absorbing with value 0.

Two implementations of the same recursions live here:

* dense functions on the whole grid (``soft_value_iteration``, ``stochastic_policy``,
  ``state_visitation`` ...), built from eight shifted copies of an array. They are the readable
  specification and what plots and path sampling use;
* :class:`GridGraph` and the ``*_graph`` functions: the same iterates on a sparse transition
  matrix over the free cells that can reach the goal, with the soft Bellman backup carried out in
  the exponential domain (``z = exp(V - phi)``, a matrix-vector product per sweep instead of
  8 exponentials per cell). The IRL learner calls these every gradient step. Tests check that
  both give the same values, policy and visitation.

Convergence rules follow the public reference code of the thesis (marinaKollmitz/learning-nav-irl):
value iteration starts from ``V = -inf`` (goal 0) and stops when no value changes by more than
``tol + rtol * |V|`` (``numpy.allclose`` with ``atol=0.01``); visitation is propagated from the
start until less than ``min_mass`` probability remains outside the goal.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

#: Grid moves (di, dj) of the 8-connected MDP; the order fixes the action index.
ACTIONS = np.array(
    [[-1, -1], [-1, 0], [-1, 1], [0, -1], [0, 1], [1, -1], [1, 0], [1, 1]], dtype=np.int64
)
#: Step length of each action in cells, |a| of Eq. 5.19 (1 or sqrt 2).
STEP_LENGTHS = np.hypot(ACTIONS[:, 0], ACTIONS[:, 1])

Cell = tuple[int, int]

_TIE_TOL = 1e-9  # equal path lengths differ only by rounding; a + b*sqrt(2) never ties otherwise


# --------------------------------------------------------------------------------------------
# Grid helpers
# --------------------------------------------------------------------------------------------


def as_cell(cell: object, *, shape: tuple[int, int], name: str = "cell") -> Cell:
    """Return ``cell`` as an ``(i, j)`` tuple of ints, raising ``ValueError`` if off the grid."""
    arr = np.asarray(cell)
    if arr.shape != (2,) or not np.issubdtype(arr.dtype, np.number):
        raise ValueError(f"{name} must be a pair of cell indices, got {cell!r}")
    if not np.all(arr == np.round(arr)):
        raise ValueError(f"{name} must have integer cell indices, got {cell!r}")
    i, j = int(arr[0]), int(arr[1])
    if not (0 <= i < shape[0] and 0 <= j < shape[1]):
        raise ValueError(f"{name} {(i, j)} lies outside the {shape[0]}x{shape[1]} grid")
    return i, j


def shift(array: np.ndarray, *, action: np.ndarray, fill: float) -> np.ndarray:
    """``out[i, j] = array[i + di, j + dj]`` (the successor's entry), ``fill`` off the grid."""
    di, dj = int(action[0]), int(action[1])
    nx, ny = array.shape[:2]
    out = np.full_like(array, fill)
    src_i = slice(max(di, 0), nx + min(di, 0))
    dst_i = slice(max(-di, 0), nx + min(-di, 0))
    src_j = slice(max(dj, 0), ny + min(dj, 0))
    dst_j = slice(max(-dj, 0), ny + min(-dj, 0))
    out[dst_i, dst_j] = array[src_i, src_j]
    return out


def successor_values(values: np.ndarray) -> np.ndarray:
    """``V(T(s, a))`` for every state and action, shape (X, Y, 8); ``-inf`` off the grid."""
    return np.stack([shift(values, action=a, fill=-np.inf) for a in ACTIONS], axis=-1)


def push_to_successors(mass: np.ndarray) -> np.ndarray:
    """Move ``mass[i, j, a]`` to cell ``(i, j) + a`` and sum per cell (the indicator of 5.17)."""
    out = np.zeros(mass.shape[:2])
    for a, action in enumerate(ACTIONS):
        out += shift(mass[:, :, a], action=-action, fill=0.0)
    return out


def octile_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Length of the shortest 8-connected path between cells on an empty grid, in cells."""
    d = np.abs(np.asarray(a, dtype=float) - np.asarray(b, dtype=float))
    lo, hi = np.minimum(d[..., 0], d[..., 1]), np.maximum(d[..., 0], d[..., 1])
    return hi + (np.sqrt(2.0) - 1.0) * lo


def octile_distance_to_set(mask: np.ndarray) -> np.ndarray:
    """Octile distance of every cell to the nearest ``True`` cell of ``mask`` (obstacles ignored).

    This is the wavefront the public code computes by value iteration with step reward -|a| from
    the nominal cells outwards; on an obstacle-free grid it equals the octile metric exactly.
    """
    targets = np.argwhere(mask)
    if len(targets) == 0:
        raise ValueError("octile_distance_to_set needs at least one target cell")
    ii, jj = np.indices(mask.shape)
    out = np.full(mask.shape, np.inf)
    for chunk in np.array_split(targets, max(1, len(targets) // 64)):
        di = np.abs(ii[..., None] - chunk[:, 0])
        dj = np.abs(jj[..., None] - chunk[:, 1])
        d = np.maximum(di, dj) + (np.sqrt(2.0) - 1.0) * np.minimum(di, dj)
        out = np.minimum(out, d.min(axis=-1))
    return out


def step_rewards(*, free: np.ndarray, step_weight: float = -1.0) -> np.ndarray:
    """The auxiliary reward r-bar of Eq. 5.21: ``step_weight * |a|`` plus -inf in obstacles."""
    r = np.broadcast_to(step_weight * STEP_LENGTHS, (*free.shape, len(ACTIONS))).copy()
    r[~free] = -np.inf
    return r


def _logsumexp_last(q: np.ndarray) -> np.ndarray:
    """Row-wise log-sum-exp over the last axis; ``-inf`` where every entry is ``-inf``."""
    m = q.max(axis=-1)
    m_safe = np.where(np.isfinite(m), m, 0.0)
    s = np.exp(q - m_safe[..., None]).sum(axis=-1)
    with np.errstate(divide="ignore"):
        return np.log(s) + m_safe


def _allclose(old: np.ndarray, new: np.ndarray, *, tol: float, rtol: float) -> bool:
    """``numpy.allclose(old, new, atol=tol, rtol=rtol)``: equal infinities count as close."""
    same = old == new
    finite = np.isfinite(old) & np.isfinite(new)
    with np.errstate(invalid="ignore"):
        diff = np.abs(np.where(finite, new - old, 0.0))
    close = same | (finite & (diff <= tol + rtol * np.abs(np.where(finite, new, 0.0))))
    return bool(close.all())


# --------------------------------------------------------------------------------------------
# Dense value iteration, policies and visitation on the whole grid
# --------------------------------------------------------------------------------------------


def value_iteration(
    *,
    rewards: np.ndarray,
    goal: Cell,
    soft: bool = True,
    tol: float = 0.01,
    rtol: float = 1e-5,
    max_iter: int = 100_000,
) -> tuple[np.ndarray, np.ndarray, int]:
    """Undiscounted value iteration with an absorbing goal (V(goal) = 0).

    ``soft=True``: the soft Bellman backup of Eq. 5.14-5.15, ``Q = r + V(T(s, a))`` and
    ``V = log sum_a exp Q``; ``soft=False``: the Bellman optimality update of Eq. 5.5 (max).
    Starts from ``V = -inf`` and stops when no value changes by more than ``tol + rtol * |V|``.

    Returns ``(values (X, Y), q_values (X, Y, 8), iterations)``; the Q-values are those of the
    last backup, so ``values = logsumexp(q_values)`` off the goal.
    """
    goal = as_cell(goal, shape=rewards.shape[:2], name="goal")
    if not np.isfinite(rewards[goal]).any():
        raise ValueError(f"goal {goal} lies inside an obstacle")
    values = np.full(rewards.shape[:2], -np.inf)
    values[goal] = 0.0
    for it in range(1, max_iter + 1):
        q = rewards + successor_values(values)
        new = _logsumexp_last(q) if soft else q.max(axis=-1)
        new[goal] = 0.0
        if np.nanmax(np.where(np.isfinite(new), new, -np.inf)) > 0.0:
            raise ValueError("value iteration diverges: a reward >= 0 gives unbounded values")
        converged = _allclose(values, new, tol=tol, rtol=rtol)
        values = new
        if converged:
            return values, q, it
    raise RuntimeError(f"value iteration did not converge in {max_iter} sweeps")


def soft_value_iteration(
    *, rewards: np.ndarray, goal: Cell, tol: float = 0.01, rtol: float = 1e-5
) -> tuple[np.ndarray, np.ndarray, int]:
    """Soft value iteration, Eq. 5.14-5.15 (see :func:`value_iteration`)."""
    return value_iteration(rewards=rewards, goal=goal, soft=True, tol=tol, rtol=rtol)


def stochastic_policy(*, values: np.ndarray, q_values: np.ndarray, goal: Cell) -> np.ndarray:
    """MaxEnt policy ``p(a|s) = exp(Q(s, a) - V(s))``, Eq. 5.16, shape (X, Y, 8).

    Rows of states that can reach the goal sum to one; rows of the (absorbing) goal, of
    obstacles and of cells cut off from the goal are zero.
    """
    finite = np.isfinite(q_values) & np.isfinite(values)[..., None]
    diff = np.where(finite, q_values - np.where(np.isfinite(values), values, 0.0)[..., None], 0.0)
    policy = np.where(finite, np.exp(np.minimum(diff, 0.0)), 0.0)
    policy[tuple(goal)] = 0.0
    return policy


def optimal_policy(*, values: np.ndarray, q_values: np.ndarray, goal: Cell) -> np.ndarray:
    """Optimal policy of Eq. 5.3-5.4: uniform over the actions that maximise Q (ties kept)."""
    best = q_values.max(axis=-1, keepdims=True)
    is_max = np.isfinite(q_values) & (q_values >= best - _TIE_TOL)
    count = is_max.sum(axis=-1, keepdims=True)
    policy = np.where(count > 0, is_max / np.maximum(count, 1), 0.0)
    policy[tuple(goal)] = 0.0
    return policy


def state_visitation(
    *,
    policy: np.ndarray,
    start: Cell,
    goal: Cell,
    min_mass: float = 0.05,
    max_steps: int = 100_000,
) -> tuple[np.ndarray, int]:
    """Expected state visitation ``sum_t p_t(s)``, Eq. 5.17 (and 5.22-5.23).

    ``p_0`` is one at ``start``; each step moves mass along the policy and absorbs what reaches
    the goal; stops once less than ``min_mass`` remains. Returns ``(visitation, steps)``; the goal
    entry is zero.
    """
    shape = policy.shape[:2]
    start = as_cell(start, shape=shape, name="start")
    goal = as_cell(goal, shape=shape, name="goal")
    p_t = np.zeros(shape)
    p_t[start] = 1.0
    total = p_t.copy()
    total[goal] = 0.0
    mass = 1.0
    for t in range(1, max_steps + 1):
        p_t = push_to_successors(policy * p_t[..., None])
        p_t[goal] = 0.0
        total += p_t
        mass = float(p_t.sum())
        if mass <= min_mass:
            return total, t
    raise RuntimeError(f"{mass:.3f} probability mass still on its way after {max_steps} steps")


def nominal_path_cells(*, free: np.ndarray, start: Cell, goal: Cell) -> np.ndarray:
    """States on any shortest obstacle-free start-goal path, S_n of Eq. 5.21-5.24.

    Solves the MDP with the auxiliary reward r-bar = r_o + r_a (step weight -1) by value
    iteration, takes the optimal policy with all tied actions, propagates it from the start and
    keeps every state with positive visitation, plus the goal.
    """
    shape = free.shape
    start = as_cell(start, shape=shape, name="start")
    goal = as_cell(goal, shape=shape, name="goal")
    for name, cell in (("start", start), ("goal", goal)):
        if not free[cell]:
            raise ValueError(f"{name} {cell} lies inside an obstacle")
    rewards = step_rewards(free=free)
    values, q, _ = value_iteration(rewards=rewards, goal=goal, soft=False, tol=0.0, rtol=0.0)
    if not np.isfinite(values[start]):
        raise ValueError(f"no obstacle-free path from {start} to {goal}")
    policy = optimal_policy(values=values, q_values=q, goal=goal)
    visits, _ = state_visitation(policy=policy, start=start, goal=goal, min_mass=1e-12)
    nominal = visits > 0.0
    nominal[goal] = True
    return nominal


def sample_path(
    *,
    policy: np.ndarray,
    start: Cell,
    goal: Cell,
    rng: np.random.Generator,
    max_steps: int = 10_000,
) -> np.ndarray:
    """Draw one start-goal cell path from a (stochastic) policy, shape (L, 2)."""
    shape = policy.shape[:2]
    state = as_cell(start, shape=shape, name="start")
    goal = as_cell(goal, shape=shape, name="goal")
    cdf = np.cumsum(policy, axis=-1)
    path = [state]
    for _ in range(max_steps):
        if state == goal:
            return np.array(path, dtype=np.int64)
        row = cdf[state]
        if row[-1] <= 0.0:
            raise ValueError(f"the policy has no action in state {state} (obstacle or cut off?)")
        a = min(int(np.searchsorted(row, rng.random() * row[-1], side="right")), len(ACTIONS) - 1)
        state = (state[0] + int(ACTIONS[a, 0]), state[1] + int(ACTIONS[a, 1]))
        path.append(state)
    raise RuntimeError(f"no path to the goal within {max_steps} steps")


def path_actions(path: np.ndarray) -> np.ndarray:
    """Action indices of an 8-connected cell path; ``ValueError`` if consecutive cells jump."""
    steps = np.diff(np.asarray(path, dtype=np.int64), axis=0)
    not_a_move = np.abs(steps).max(axis=1, initial=0) != 1
    if not_a_move.any():
        bad = int(np.flatnonzero(not_a_move)[0])
        raise ValueError(
            f"path is not 8-connected: step {bad} goes from {tuple(path[bad])} "
            f"to {tuple(path[bad + 1])}"
        )
    code = (steps[:, 0] + 1) * 3 + (steps[:, 1] + 1)
    lookup = np.full(9, -1)
    lookup[(ACTIONS[:, 0] + 1) * 3 + (ACTIONS[:, 1] + 1)] = np.arange(len(ACTIONS))
    return lookup[code]


# --------------------------------------------------------------------------------------------
# The same recursions on a sparse transition graph (fast path for IRL)
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class GridGraph:
    """Transitions among the free cells that can reach ``goal``; the goal has none (absorbing).

    Transitions are stored in CSR order (sorted by source state): ``rows[e] -> cols[e]`` by
    action ``action[e]``. States outside the graph (obstacles, cut-off cells) have V = -inf.
    """

    shape: tuple[int, int]
    cells: np.ndarray  # (n, 2) cell of each state
    index: np.ndarray  # (X, Y) state of each cell, -1 outside the graph
    goal: int
    rows: np.ndarray  # (m,) source state of each transition
    cols: np.ndarray  # (m,) successor state
    action: np.ndarray  # (m,) action index into ACTIONS
    indptr: np.ndarray  # (n + 1,) CSR row pointer
    radius: int  # steps from the farthest state to the goal: the sweep that reaches it last

    @property
    def n_states(self) -> int:
        return len(self.cells)

    @property
    def step_length(self) -> np.ndarray:
        """|a| of each transition, in cells."""
        return STEP_LENGTHS[self.action]

    def state(self, cell: Cell, *, name: str = "cell") -> int:
        """State index of a cell; ``ValueError`` if it is an obstacle or cannot reach the goal."""
        cell = as_cell(cell, shape=self.shape, name=name)
        s = int(self.index[cell])
        if s < 0:
            raise ValueError(f"{name} {cell} is an obstacle or cannot reach the goal")
        return s

    def to_grid(self, values: np.ndarray, *, fill: float = 0.0) -> np.ndarray:
        """Scatter per-state values back onto the (X, Y) grid."""
        out = np.full(self.shape, fill, dtype=float)
        out[self.cells[:, 0], self.cells[:, 1]] = values
        return out

    def policy_to_grid(self, policy: np.ndarray) -> np.ndarray:
        """Scatter per-transition probabilities onto an (X, Y, 8) policy array."""
        out = np.zeros((*self.shape, len(ACTIONS)))
        cells = self.cells[self.rows]
        out[cells[:, 0], cells[:, 1], self.action] = policy
        return out


def build_grid_graph(*, free: np.ndarray, goal: Cell) -> GridGraph:
    """Build the transition graph of the free cells connected to ``goal``."""
    free = np.asarray(free, dtype=bool)
    shape = (int(free.shape[0]), int(free.shape[1]))
    goal = as_cell(goal, shape=shape, name="goal")
    if not free[goal]:
        raise ValueError(f"goal {goal} lies inside an obstacle")
    # Breadth-first wave from the goal over free cells: the component and its radius in sweeps.
    reached = np.zeros(shape, dtype=bool)
    reached[goal] = True
    front = reached.copy()
    radius = -1
    while front.any():
        grown = np.zeros(shape, dtype=bool)
        for a in ACTIONS:
            grown |= shift(front, action=a, fill=False)
        front = grown & free & ~reached
        reached |= front
        radius += 1
    cells = np.argwhere(reached)
    index = np.full(shape, -1, dtype=np.int64)
    index[cells[:, 0], cells[:, 1]] = np.arange(len(cells))
    succ = cells[:, None, :] + ACTIONS[None, :, :]
    inside = (succ[..., 0] >= 0) & (succ[..., 0] < shape[0])
    inside &= (succ[..., 1] >= 0) & (succ[..., 1] < shape[1])
    succ_index = np.full(inside.shape, -1, dtype=np.int64)
    succ_index[inside] = index[succ[..., 0][inside], succ[..., 1][inside]]
    valid = succ_index >= 0
    g = int(index[goal])
    valid[g] = False
    rows, acts = np.nonzero(valid)
    indptr = np.concatenate([[0], np.cumsum(valid.sum(axis=1))]).astype(np.int64)
    return GridGraph(
        shape=shape,
        cells=cells,
        index=index,
        goal=g,
        rows=rows.astype(np.int64),
        cols=succ_index[rows, acts],
        action=acts.astype(np.int64),
        indptr=indptr,
        radius=radius,
    )


@dataclass(frozen=True)
class SoftSolution:
    """Converged soft values and the MaxEnt policy on a :class:`GridGraph`."""

    values: np.ndarray  # (n,) V(s), 0 at the goal
    policy: np.ndarray  # (m,) p(a|s) per transition, Eq. 5.16
    sweeps: int


def _row_max(graph: GridGraph, x: np.ndarray) -> np.ndarray:
    out = np.full(graph.n_states, -np.inf)
    nonempty = graph.indptr[:-1] < graph.indptr[1:]
    out[nonempty] = np.maximum.reduceat(x, graph.indptr[:-1][nonempty])
    return out


def _row_sum(graph: GridGraph, x: np.ndarray) -> np.ndarray:
    out = np.zeros(graph.n_states)
    nonempty = graph.indptr[:-1] < graph.indptr[1:]
    out[nonempty] = np.add.reduceat(x, graph.indptr[:-1][nonempty])
    return out


def _soft_vi_log(
    graph: GridGraph, rewards: np.ndarray, *, tol: float, rtol: float, max_iter: int
) -> SoftSolution:
    """Soft value iteration in the log domain (robust for any reward scale)."""
    values = np.full(graph.n_states, -np.inf)
    values[graph.goal] = 0.0
    for it in range(1, max_iter + 1):
        q = rewards + values[graph.cols]
        m = _row_max(graph, q)
        m_safe = np.where(np.isfinite(m), m, 0.0)
        with np.errstate(divide="ignore"):
            new = np.log(_row_sum(graph, np.exp(q - m_safe[graph.rows]))) + m_safe
        new[graph.goal] = 0.0
        if np.max(new) > 0.0:
            raise ValueError("value iteration diverges: a reward >= 0 gives unbounded values")
        converged = _allclose(values, new, tol=tol, rtol=rtol)
        values = new
        if converged:
            with np.errstate(invalid="ignore"):
                policy = np.exp(q - values[graph.rows])
            policy[~np.isfinite(q)] = 0.0
            return SoftSolution(values=values, policy=policy, sweeps=it)
    raise RuntimeError(f"value iteration did not converge in {max_iter} sweeps")


def soft_value_iteration_graph(
    *,
    graph: GridGraph,
    rewards: np.ndarray,
    potential: np.ndarray | None = None,
    tol: float = 0.01,
    rtol: float = 1e-5,
    max_iter: int = 100_000,
) -> SoftSolution:
    """Soft value iteration (Eq. 5.14-5.15) and policy (5.16) on a graph, per-transition rewards.

    Produces the same iterates and stopping sweep as :func:`soft_value_iteration`. With a finite
    ``potential`` phi close to the solution (e.g. the values of the previous IRL step) the backup
    runs in the exponential domain, ``z = exp(V - phi)``,
    ``z_k+1(s) = sum_a exp(r(s, a) + phi(s') - phi(s)) z_k(s')``: one sparse product per sweep.
    The shaping keeps z near one, so nothing under- or overflows; if it would, the log-domain
    backup is used instead.
    """
    if potential is None:
        return _soft_vi_log(graph, rewards, tol=tol, rtol=rtol, max_iter=max_iter)
    phi = np.asarray(potential, dtype=float) - potential[graph.goal]
    shaped = rewards + phi[graph.cols] - phi[graph.rows]
    if not np.all(np.isfinite(shaped)) or shaped.max() > 600.0 or shaped.min() < -600.0:
        return _soft_vi_log(graph, rewards, tol=tol, rtol=rtol, max_iter=max_iter)
    kernel = np.exp(shaped)
    n = graph.n_states
    matrix = sp.csr_matrix((kernel, graph.cols, graph.indptr), shape=(n, n))
    z = np.zeros(n)
    z[graph.goal] = 1.0
    log_z = np.full(n, -np.inf)
    log_z[graph.goal] = 0.0
    for it in range(1, max_iter + 1):
        z_prev = z
        z = matrix @ z_prev
        z[graph.goal] = 1.0
        if it < graph.radius:
            continue  # the value wave has not reached every state: cannot have converged
        if not (np.all(z > 1e-280) and np.all(z < 1e280)):
            return _soft_vi_log(graph, rewards, tol=tol, rtol=rtol, max_iter=max_iter)
        log_prev, log_z = log_z, np.log(z)
        values = log_z + phi
        if values.max() > 1e-12:
            raise ValueError("value iteration diverges: a reward >= 0 gives unbounded values")
        if np.all(np.abs(log_z - log_prev) <= tol + rtol * np.abs(values)):
            policy = kernel * z_prev[graph.cols] / z[graph.rows]
            values[graph.goal] = 0.0
            return SoftSolution(values=values, policy=policy, sweeps=it)
    raise RuntimeError(f"value iteration did not converge in {max_iter} sweeps")


def state_visitation_graph(
    *,
    graph: GridGraph,
    policy: np.ndarray,
    start: int,
    min_mass: float = 0.05,
    max_steps: int = 100_000,
) -> tuple[np.ndarray, int]:
    """Expected state visitation (Eq. 5.17) on a graph; same rule as :func:`state_visitation`."""
    n = graph.n_states
    transpose = sp.csr_matrix((policy, graph.cols, graph.indptr), shape=(n, n)).T.tocsr()
    p_t = np.zeros(n)
    p_t[start] = 1.0
    total = p_t.copy()
    total[graph.goal] = 0.0
    mass = 1.0
    for t in range(1, max_steps + 1):
        p_t = transpose @ p_t
        p_t[graph.goal] = 0.0
        total += p_t
        mass = p_t.sum()
        if mass <= min_mass:
            return total, t
    raise RuntimeError(f"{mass:.3f} probability mass still on its way after {max_steps} steps")
