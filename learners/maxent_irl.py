"""Maximum-Entropy IRL of socially compliant navigation, thesis Sec. 5.4.2-5.4.3.

The reward (Eq. 5.18-5.27) for a robot passing standing people on an 8-connected grid, in the
cell-based parametrization of the public reference code (``../shared/data/passing-demos``):

    r(s, a) = c |a|  +  A sum_p exp(-d_p(s)^2 / (2 w^2))  +  0.01 k d_n(s)^2,   -inf in obstacles

with |a| the step length in cells, d_p the distance in cells to person p, d_n the octile distance
in cells to the nominal paths S_n (Eq. 5.20-5.24) and theta = (c, A, w, k). The same reward in
metres is :class:`RewardParams` (``from_cell_params`` / ``to_cell_params``).

Learning maximises the demonstrations' log-likelihood (Eq. 5.10) with the gradient of
Eq. 5.12-5.13 (demonstrated minus expected reward derivatives, the expectation from soft value
iteration and state visitation) and Adam with L2, exactly as published: lr 0.1, weight decay
0.01 lr, every 100 steps lr x 0.8 and a fresh optimizer state, at most 500 steps, stop when the
log-likelihood changes by < 0.01 and every gradient component is < 0.1, clamp c, A, k <= 0 and
w >= 0 after each step.

Demonstrations that share start, goal and people share one MDP solve per step; each MDP is
solved on a sparse graph, warm-started in the exponential domain from the previous step's values
(:mod:`canny_twin.learners.grid_mdp`).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from canny_twin.checks import require_int, require_real
from canny_twin.learners import grid_mdp
from canny_twin.learners.grid_mdp import Cell, GridGraph

#: The public code scales the deviation term by 0.01 so that k's gradient is of order one.
DEVIATION_SCALE = 0.01
#: Published start of the optimisation, (c, A, w, k) in cells.
PUBLISHED_INIT = (-5.0, -5.0, 5.0, -0.01)
#: Published result on the 26 passing_2 demonstrations, (c, A, w, k) in cells.
PUBLISHED_PASSING_2 = (-5.4126, -4.9072, 5.4563, -0.8735)
PARAM_NAMES = ("c", "A", "w", "k")


# --------------------------------------------------------------------------------------------
# Parameters and configuration
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class RewardParams:
    """The social navigation reward of Eq. 5.19-5.25 in metres, for a grid of given resolution.

    The state terms are rewards per visited cell, so they depend on the resolution (a finer grid
    visits more cells); the conversion keeps the reward of every path unchanged.
    """

    step_per_m: float
    """c_a of Eq. 5.19: reward per metre travelled (<= 0)."""
    personal_amplitude: float
    """a_p of Eq. 5.25: reward per step at the person's position (<= 0)."""
    personal_width_m: float
    """Width w of the personal-space Gaussian in metres; sigma_p = 1 / (2 w^2)."""
    deviation_per_m2: float
    """a_d of Eq. 5.20: reward per step per squared metre off the nominal paths (<= 0)."""

    @property
    def sigma_p(self) -> float:
        """sigma_p of Eq. 5.25 in 1/m^2."""
        return 1.0 / (2.0 * self.personal_width_m**2)


def from_cell_params(cell_params: Sequence[float], *, resolution: float) -> RewardParams:
    """Metric parameters from the public code's (c, A, w, k) in cells."""
    c, a, w, k = (float(x) for x in cell_params)
    return RewardParams(
        step_per_m=c / resolution,
        personal_amplitude=a,
        personal_width_m=w * resolution,
        deviation_per_m2=DEVIATION_SCALE * k / resolution**2,
    )


def to_cell_params(params: RewardParams, *, resolution: float) -> np.ndarray:
    """The public code's (c, A, w, k) in cells from metric parameters."""
    return np.array(
        [
            params.step_per_m * resolution,
            params.personal_amplitude,
            params.personal_width_m / resolution,
            params.deviation_per_m2 * resolution**2 / DEVIATION_SCALE,
        ]
    )


STOP_RULES = ("published", "projected")


@dataclass(frozen=True)
class IRLConfig:
    """Settings of one IRL run; the defaults are the published ones."""

    learning_rate: float = 0.1
    """Adam learning rate at the start."""
    weight_decay: float = 0.01
    """L2 weight as a fraction of the current learning rate (Adam weight_decay = 0.01 lr)."""
    lr_decay: float = 0.8
    """Factor applied to the learning rate every ``lr_decay_every`` steps."""
    lr_decay_every: int = 100
    """Steps between learning-rate decays; each decay also resets Adam's moment estimates."""
    max_iterations: int = 500
    """Upper bound on gradient steps."""
    ll_tol: float = 0.01
    """Converged once the log-likelihood changes by less than this ..."""
    grad_tol: float = 0.1
    """... and every gradient component is smaller than this."""
    init: tuple[float, float, float, float] = PUBLISHED_INIT
    """Starting (c, A, w, k) in cells."""
    stop_rule: str = "published"
    """``"published"``: after each step, the log-likelihood change and the raw gradient are
    tested. ``"projected"``: before each step, the change and the gradient left once the
    components that push a clamped parameter further out are removed
    (:func:`projected_gradient`); a parameter held on its clamp with its gradient still pushing
    out (k at 0 with dL/dk > 0) then no longer keeps the run going to ``max_iterations`` with
    nothing left to gain. The run stops at the theta that met the rule."""
    adam_betas: tuple[float, float] = (0.9, 0.999)
    """Adam's moment decay rates (torch defaults)."""
    adam_eps: float = 1e-8
    """Adam's denominator offset (torch default)."""
    vi_tol: float = 0.01
    """Soft value iteration stops when no value changes by more than vi_tol + vi_rtol |V|."""
    vi_rtol: float = 1e-5
    """Relative part of that test (numpy.allclose's default, as in the public code)."""
    min_mass: float = 0.05
    """State visitation is propagated until less probability mass than this remains."""

    def __post_init__(self) -> None:
        owner = "IRLConfig"
        for name in ("learning_rate", "ll_tol", "grad_tol", "vi_tol", "adam_eps"):
            require_real(owner, name, getattr(self, name), low=0.0, open_low=True)
        for name in ("weight_decay", "vi_rtol", "min_mass"):
            require_real(owner, name, getattr(self, name), low=0.0)
        require_real(owner, "lr_decay", self.lr_decay, low=0.0, high=1.0, open_low=True)
        require_int(owner, "max_iterations", self.max_iterations, low=1)
        require_int(owner, "lr_decay_every", self.lr_decay_every, low=1)
        init = np.asarray(self.init, dtype=float)
        if init.shape != (4,) or not np.isfinite(init).all():
            raise ValueError(f"IRLConfig.init must be four finite numbers (c, A, w, k), got "
                             f"{self.init!r}")  # fmt: skip
        if self.stop_rule not in STOP_RULES:
            raise ValueError(f"stop_rule must be one of {STOP_RULES}, got {self.stop_rule!r}")


# --------------------------------------------------------------------------------------------
# Demonstrations and the reward on the grid
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class GridDemo:
    """A demonstration: an 8-connected cell path (start first, goal last) and the people cells."""

    path: np.ndarray
    people: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), dtype=np.int64))

    @property
    def start(self) -> Cell:
        return int(self.path[0, 0]), int(self.path[0, 1])

    @property
    def goal(self) -> Cell:
        return int(self.path[-1, 0]), int(self.path[-1, 1])


def validate_demo(demo: GridDemo, *, free: np.ndarray) -> GridDemo:
    """Check a demonstration against the grid; return it with integer arrays or raise ValueError."""
    path = np.asarray(demo.path)
    people = np.asarray(demo.people).reshape(-1, 2)
    if path.ndim != 2 or path.shape[1] != 2 or len(path) < 2:
        raise ValueError(f"a demonstration path must be (L >= 2, 2) cells, got {path.shape}")
    if not np.all(path == np.round(path)) or not np.all(people == np.round(people)):
        raise ValueError("demonstration cells must be integer indices")
    path, people = path.astype(np.int64), people.astype(np.int64)
    shape = free.shape
    for name, cells in (("path", path), ("people", people)):
        off = (cells < 0).any(axis=1) | (cells[:, 0] >= shape[0]) | (cells[:, 1] >= shape[1])
        if off.any():
            cell = tuple(int(x) for x in cells[np.flatnonzero(off)[0]])
            raise ValueError(f"demonstration {name} cell {cell} leaves the {shape} grid")
    grid_mdp.path_actions(path)  # raises on jumps
    blocked = ~free[path[:, 0], path[:, 1]]
    if blocked[-1]:
        raise ValueError(f"the goal {tuple(int(x) for x in path[-1])} lies inside an obstacle")
    if blocked.any():
        cell = tuple(int(x) for x in path[np.flatnonzero(blocked)[0]])
        raise ValueError(f"demonstration path enters obstacle cell {cell}")
    if (np.all(path[:-1] == path[-1], axis=1)).any():
        raise ValueError("demonstration path visits its goal before its end")
    return GridDemo(path=path, people=people)


@dataclass(frozen=True)
class SocialFeatures:
    """Per-state quantities of the reward for one (start, goal, people) scene, on the grid."""

    person_dist2: np.ndarray  # (P, X, Y) squared distance in cells to each person
    nominal: np.ndarray  # (X, Y) bool, S_n of Eq. 5.24
    nominal_dist2: np.ndarray  # (X, Y) squared octile distance in cells to S_n


def social_features(
    *, free: np.ndarray, start: Cell, goal: Cell, people: np.ndarray
) -> SocialFeatures:
    """Distances to the people and to the nominal start-goal paths (Eq. 5.20-5.25)."""
    nominal = grid_mdp.nominal_path_cells(free=free, start=start, goal=goal)
    ii, jj = np.indices(free.shape)
    people = np.asarray(people, dtype=float).reshape(-1, 2)
    d2 = (ii[None] - people[:, 0, None, None]) ** 2 + (jj[None] - people[:, 1, None, None]) ** 2
    return SocialFeatures(
        person_dist2=d2,
        nominal=nominal,
        nominal_dist2=grid_mdp.octile_distance_to_set(nominal) ** 2,
    )


def _state_reward(theta: np.ndarray, dist2: np.ndarray, nominal_dist2: np.ndarray) -> np.ndarray:
    """r_p + r_d of Eq. 5.20 and 5.25 (people on the first axis of ``dist2``)."""
    _, a, w, k = theta
    with np.errstate(divide="ignore", invalid="ignore"):
        gauss = np.exp(-dist2 / (2.0 * w * w)) if w > 0 else (dist2 == 0).astype(float)
    return a * gauss.sum(axis=0) + DEVIATION_SCALE * k * nominal_dist2


def social_reward(
    *, theta: Sequence[float], free: np.ndarray, goal: Cell, features: SocialFeatures
) -> np.ndarray:
    """The state-action reward of Eq. 5.27 on the grid, shape (X, Y, 8); 0 at the goal (5.26)."""
    theta = np.asarray(theta, dtype=float)
    state = _state_reward(theta, features.person_dist2, features.nominal_dist2)
    r = theta[0] * grid_mdp.STEP_LENGTHS[None, None, :] + state[..., None]
    r[~free] = -np.inf
    r[tuple(goal)] = 0.0
    return r


# --------------------------------------------------------------------------------------------
# Log-likelihood and gradient (Eq. 5.10-5.13)
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class DemoGroup:
    """Demonstrations sharing start, goal and people, and all that does not depend on theta."""

    start: Cell
    goal: Cell
    people: np.ndarray
    n_demos: int
    graph: GridGraph
    start_state: int
    features: SocialFeatures
    dist2: np.ndarray  # (P, n) per graph state
    nominal_dist2: np.ndarray  # (n,)
    demo_transitions: np.ndarray  # transition ids of all demonstrated (s, a), with repeats
    demo_state_counts: np.ndarray  # (n,) how often each state is left in the demonstrations
    demo_step_length: float  # total |a| over all demonstrated steps


def group_demos(*, free: np.ndarray, demos: Sequence[GridDemo]) -> tuple[DemoGroup, ...]:
    """Validate demonstrations and group them by (start, goal, people)."""
    if len(demos) == 0:
        raise ValueError("no demonstrations given")
    free = np.asarray(free, dtype=bool)
    keyed: dict[tuple, list[GridDemo]] = {}
    for demo in demos:
        demo = validate_demo(demo, free=free)
        people_key = tuple(sorted(map(tuple, demo.people.tolist())))
        keyed.setdefault((demo.start, demo.goal, people_key), []).append(demo)
    groups = []
    for (start, goal, _), members in keyed.items():
        graph = grid_mdp.build_grid_graph(free=free, goal=goal)
        start_state = graph.state(start, name="start")
        features = social_features(free=free, start=start, goal=goal, people=members[0].people)
        lookup = np.full((graph.n_states, len(grid_mdp.ACTIONS)), -1, dtype=np.int64)
        lookup[graph.rows, graph.action] = np.arange(len(graph.rows))
        transitions = []
        for demo in members:
            states = graph.index[demo.path[:-1, 0], demo.path[:-1, 1]]
            transitions.append(lookup[states, grid_mdp.path_actions(demo.path)])
        ids = np.concatenate(transitions)
        if (ids < 0).any():
            raise ValueError("a demonstration leaves the goal's free component")
        cells = graph.cells
        groups.append(
            DemoGroup(
                start=start,
                goal=goal,
                people=members[0].people,
                n_demos=len(members),
                graph=graph,
                start_state=start_state,
                features=features,
                dist2=features.person_dist2[:, cells[:, 0], cells[:, 1]],
                nominal_dist2=features.nominal_dist2[cells[:, 0], cells[:, 1]],
                demo_transitions=ids,
                demo_state_counts=np.bincount(graph.rows[ids], minlength=graph.n_states),
                demo_step_length=float(graph.step_length[ids].sum()),
            )
        )
    return tuple(groups)


@dataclass(frozen=True)
class Evaluation:
    """Log-likelihood of the demonstrations at theta, its gradient and the MDP solutions."""

    log_likelihood: float
    gradient: np.ndarray  # dL/dtheta, (c, A, w, k)
    values: tuple[np.ndarray, ...]  # soft values per group (warm start for the next step)
    policies: tuple[np.ndarray, ...]  # per-transition policy per group
    visitations: tuple[np.ndarray, ...]  # expected state visitation per group


def _state_derivatives(theta: np.ndarray, group: DemoGroup) -> np.ndarray:
    """d r(s) / d(A, w, k) for every graph state, shape (3, n)."""
    _, a, w, _ = theta
    if w > 0:
        gauss = np.exp(-group.dist2 / (2.0 * w * w))
        d_a = gauss.sum(axis=0)
        d_w = a * (gauss * group.dist2).sum(axis=0) / w**3
    else:  # the Gaussian degenerates to an indicator of the person's cell
        d_a = (group.dist2 == 0).sum(axis=0).astype(float)
        d_w = np.zeros_like(d_a)
    return np.stack([d_a, d_w, DEVIATION_SCALE * group.nominal_dist2])


def evaluate(
    *,
    theta: Sequence[float],
    groups: Sequence[DemoGroup],
    config: IRLConfig = IRLConfig(),
    potentials: Sequence[np.ndarray | None] | None = None,
) -> Evaluation:
    """Log-likelihood (Eq. 5.10) and its gradient (Eq. 5.12-5.13) at theta = (c, A, w, k).

    Per group: soft value iteration and policy (5.14-5.16), state visitation (5.17), then
    ``grad = sum_demos sum_(s,a) dr/dtheta - N sum_s D(s) sum_a p(a|s) dr/dtheta``.
    ``potentials`` (values of a nearby theta, per group) only speed up value iteration.
    """
    theta = np.asarray(theta, dtype=float)
    total_ll, grad = 0.0, np.zeros(4)
    values, policies, visits = [], [], []
    for gi, group in enumerate(groups):
        graph = group.graph
        derivs = _state_derivatives(theta, group)
        state_r = theta[1] * derivs[0] + theta[3] * derivs[2]
        rewards = theta[0] * graph.step_length + state_r[graph.rows]
        sol = grid_mdp.soft_value_iteration_graph(
            graph=graph,
            rewards=rewards,
            potential=None if potentials is None else potentials[gi],
            tol=config.vi_tol,
            rtol=config.vi_rtol,
        )
        visit, _ = grid_mdp.state_visitation_graph(
            graph=graph, policy=sol.policy, start=group.start_state, min_mass=config.min_mass
        )
        p_demo = sol.policy[group.demo_transitions]
        with np.errstate(divide="ignore"):
            total_ll += float(np.log(p_demo[p_demo > 0]).sum())  # as published: skip p = 0
        n = group.n_demos
        expected_step = float(np.dot(visit[graph.rows], sol.policy * graph.step_length))
        grad[0] += group.demo_step_length - n * expected_step
        grad[1:] += derivs @ group.demo_state_counts - n * (derivs @ visit)
        values.append(sol.values)
        policies.append(sol.policy)
        visits.append(visit)
    return Evaluation(
        log_likelihood=total_ll,
        gradient=grad,
        values=tuple(values),
        policies=tuple(policies),
        visitations=tuple(visits),
    )


# --------------------------------------------------------------------------------------------
# Optimisation
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class IRLResult:
    """Outcome of :func:`maxent_irl`."""

    theta: np.ndarray
    """Learned (c, A, w, k) in the public code's cell parametrization."""
    params: RewardParams
    """The same reward in metres."""
    iterations: int
    """Gradient steps taken."""
    converged: bool
    """Whether the stopping rule fired before ``max_iterations``."""
    log_likelihood: np.ndarray
    """Log-likelihood of the demonstrations before each step."""
    gradients: np.ndarray
    """dL/dtheta before each step, shape (iterations, 4)."""
    thetas: np.ndarray
    """theta after each step, shape (iterations, 4)."""
    wall_s: float
    """Wall time of the run (grouping, features and optimisation)."""


def projected_gradient(theta: np.ndarray, gradient: np.ndarray) -> np.ndarray:
    """dL/dtheta with the components that push a clamped parameter further out of its range
    (c, A, k > 0 or w < 0) set to zero: what is left is what the optimiser can still use."""
    g = np.asarray(gradient, float).copy()
    upper = np.array([True, True, False, True])  # c, A, k <= 0; w >= 0
    at_bound = np.asarray(theta, float) == 0.0
    g[at_bound & upper & (g > 0)] = 0.0
    g[at_bound & ~upper & (g < 0)] = 0.0
    return g


def _clamp(theta: np.ndarray) -> np.ndarray:
    """Valid ranges of the published code: c, A, k <= 0 and w >= 0."""
    return np.array(
        [min(theta[0], 0.0), min(theta[1], 0.0), max(theta[2], 0.0), min(theta[3], 0.0)]
    )


def _converged(ev: Evaluation, prev_ll: float, gradient: np.ndarray, config: IRLConfig) -> bool:
    """The stopping rule: log-likelihood change < ll_tol and every |gradient| < grad_tol."""
    return bool(
        abs(ev.log_likelihood - prev_ll) < config.ll_tol
        and np.max(np.abs(gradient)) < config.grad_tol
    )


class AdamAscent:
    """Gradient ascent on a log-likelihood with Adam as published: the loss -L with L2 added
    to its gradient (torch.optim.Adam semantics, ``weight_decay * lr``), the learning rate times
    ``lr_decay`` every ``lr_decay_every`` steps and a fresh optimizer state then. Shared by the
    static learner here and the time-extended one (:mod:`canny_twin.learners.timed_irl`)."""

    def __init__(self, config: IRLConfig, n: int) -> None:
        self.config = config
        self.lr = config.learning_rate
        self._n = n
        self._reset()

    def _reset(self) -> None:
        self.m, self.v, self.t = np.zeros(self._n), np.zeros(self._n), 0

    def step(self, theta: np.ndarray, gradient: np.ndarray, step: int) -> np.ndarray:
        """theta after gradient step number ``step`` (0-based), before any clamping."""
        config = self.config
        beta1, beta2 = config.adam_betas
        g = -gradient + config.weight_decay * self.lr * theta
        self.t += 1
        self.m = beta1 * self.m + (1.0 - beta1) * g
        self.v = beta2 * self.v + (1.0 - beta2) * g * g
        denom = np.sqrt(self.v) / np.sqrt(1.0 - beta2**self.t) + config.adam_eps
        out = theta - self.lr / (1.0 - beta1**self.t) * self.m / denom
        if step != 0 and step % config.lr_decay_every == 0:
            self.lr *= config.lr_decay
            self._reset()
        return out


def maxent_irl(
    *,
    free: np.ndarray,
    demos: Sequence[GridDemo],
    config: IRLConfig = IRLConfig(),
    resolution: float = 0.1,
    callback: Callable[[int, np.ndarray, Evaluation], None] | None = None,
) -> IRLResult:
    """Learn (c, A, w, k) from grid demonstrations by MaxEnt IRL with Adam (published settings).

    ``free`` marks the traversable cells (e.g. ``costmap < 99``); ``resolution`` (m per cell)
    only converts the result to :class:`RewardParams`. ``callback(step, theta, evaluation)`` is
    called before each step.
    """
    t0 = time.perf_counter()
    free = np.asarray(free)
    if free.ndim != 2 or free.dtype != bool or not free.any():
        raise ValueError(f"free must be a 2-D boolean grid with a free cell, got {free.dtype} "
                         f"{free.shape}")  # fmt: skip
    if len(demos) == 0:
        raise ValueError("maxent_irl needs at least one demonstration")
    groups = group_demos(free=free, demos=demos)
    theta = np.asarray(config.init, dtype=float).copy()
    adam = AdamAscent(config, 4)
    potentials: Sequence[np.ndarray | None] | None = None
    lls, grads, thetas = [], [], []
    prev_ll, converged = -np.inf, False
    projected = config.stop_rule == "projected"
    for step in range(config.max_iterations):
        ev = evaluate(theta=theta, groups=groups, config=config, potentials=potentials)
        potentials = ev.values
        if callback is not None:
            callback(step, theta.copy(), ev)
        if projected and _converged(ev, prev_ll, projected_gradient(theta, ev.gradient), config):
            lls.append(ev.log_likelihood)
            grads.append(ev.gradient)
            thetas.append(theta)  # no step taken: theta stays the one that met the rule
            converged = True
            break
        theta = _clamp(adam.step(theta, ev.gradient, step))
        lls.append(ev.log_likelihood)
        grads.append(ev.gradient)
        thetas.append(theta)
        if not projected and _converged(ev, prev_ll, ev.gradient, config):
            converged = True
            break
        prev_ll = ev.log_likelihood
    return IRLResult(
        theta=theta,
        params=from_cell_params(theta, resolution=resolution),
        iterations=len(lls),
        converged=converged,
        log_likelihood=np.array(lls),
        gradients=np.array(grads),
        thetas=np.array(thetas),
        wall_s=time.perf_counter() - t0,
    )


# --------------------------------------------------------------------------------------------
# Using a learned reward
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PolicySolution:
    """A learned reward solved for one scene, on the (X, Y) grid."""

    reward: np.ndarray  # (X, Y, 8) r(s, a), -inf in obstacles
    state_reward: np.ndarray  # (X, Y) r_p + r_d (what Fig. 5.12 shows), nan in obstacles
    values: np.ndarray  # (X, Y) soft values, -inf where the goal is out of reach
    policy: np.ndarray  # (X, Y, 8) p(a|s)
    visitation: np.ndarray | None  # (X, Y) expected visits from the start (None: not asked)
    nominal: np.ndarray  # (X, Y) nominal path cells


def solve_policy(
    *,
    theta: Sequence[float],
    free: np.ndarray,
    start: Cell,
    goal: Cell,
    people: np.ndarray,
    config: IRLConfig = IRLConfig(),
    visitation: bool = True,
) -> PolicySolution:
    """Soft values, MaxEnt policy and (``visitation``) the expected visits of a reward (cell
    parameters) in a scene; a caller that only drives the policy skips the visits."""
    free = np.asarray(free, dtype=bool)
    start = grid_mdp.as_cell(start, shape=free.shape, name="start")
    goal = grid_mdp.as_cell(goal, shape=free.shape, name="goal")
    features = social_features(free=free, start=start, goal=goal, people=people)
    reward = social_reward(theta=theta, free=free, goal=goal, features=features)
    graph = grid_mdp.build_grid_graph(free=free, goal=goal)
    cells = graph.cells[graph.rows]
    sol = grid_mdp.soft_value_iteration_graph(
        graph=graph,
        rewards=reward[cells[:, 0], cells[:, 1], graph.action],
        tol=config.vi_tol,
        rtol=config.vi_rtol,
    )
    visit = None
    if visitation:
        visit, _ = grid_mdp.state_visitation_graph(
            graph=graph,
            policy=sol.policy,
            start=graph.state(start, name="start"),
            min_mass=config.min_mass,
        )
    state = _state_reward(np.asarray(theta, float), features.person_dist2, features.nominal_dist2)
    return PolicySolution(
        reward=reward,
        state_reward=np.where(free, state, np.nan),
        values=graph.to_grid(sol.values, fill=-np.inf),
        policy=graph.policy_to_grid(sol.policy),
        visitation=None if visit is None else graph.to_grid(visit),
        nominal=features.nominal,
    )
