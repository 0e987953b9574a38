"""Chapter 5 benchmark: MaxEnt IRL of social navigation, the thesis' figures beside ours.

Writes ``results/social_navigation.json`` and PNG plots. Sections (one function each):

* ``real``: IRL on the study's 26 real ``passing_2`` force demonstrations with the published
  settings; parameters against the published ones, iterations, wall time, and the Fig. 5.11 path
  properties of the demonstrations beside those of paths sampled from the learned policy.

* ``twin``: simulated participants (cycles 1 and 2 with pushes and IRL, path replay), Fig. 5.11
  for the population, Fig. 5.12/5.13 heatmaps, a rerun replay.
* ``ppo``: Stable-Baselines3 PPO on CannyPush-v0 after a fixed budget against the IRL policy.

    python benchmarks/social_navigation.py [--quick] [--data PATH] [--out results]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import numpy as np

from canny_twin.atomic import write_json
from canny_twin.backends import Backend, run_shards
from canny_twin.cli_args import add_backend_arguments, backend_from_args
from canny_twin.data import passing_demos as pdm
from canny_twin.learners import grid_mdp
from canny_twin.learners import maxent_irl as mi
from canny_twin.provenance import REPO, provenance
from canny_twin.scenes.force_stick import MAX_PUSH_FORCE
from canny_twin.scenes.people import TOUCH_N

#: Published figures (../shared/data/passing-demos/README.md, thesis Sec. 5.5.3 and Fig. 5.11).
PUBLISHED = {
    "params": dict(zip(mi.PARAM_NAMES, mi.PUBLISHED_PASSING_2, strict=True)),
    "iterations": 190,  # "converges after about 190 iterations"
    "thesis_wall_s": 120.0,  # "under 2 min for 100 to 250 iterations on the experiment laptop"
    "demos": {"length_m": (6.76, 0.16), "min_dist_m": (0.74, 0.10), "area_m2": (2.39, 0.45)},
}
TARGET_WALL_S = 2.0  # s, one IRL run on the 26 demonstrations, 2-core machine


def _stats(values: list[float]) -> dict[str, float]:
    arr = np.asarray(values, dtype=float)
    return {"mean": float(arr.mean()), "std": float(arr.std()), "n": int(arr.size)}


def _summary(props: list[pdm.PathProperties]) -> dict[str, dict[str, float]]:
    return {
        name: _stats([getattr(p, name) for p in props])
        for name in ("length_m", "min_dist_m", "area_m2")
    }


def run_real(*, data: Path | None, quick: bool, seed: int, out: Path) -> dict:
    """IRL on the real passing_2 demonstrations; parameters, timing and path properties."""
    real = pdm.load_passing_demos(data)
    costmap, demos = real.costmap, real.cycle("passing_2")
    grid_demos = [mi.GridDemo(path=d.grid_path, people=d.people_cells) for d in demos]
    free = costmap.free()
    config = mi.IRLConfig()

    repeats = 1 if quick else 3
    walls, result = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        result = mi.maxent_irl(
            free=free, demos=grid_demos, config=config, resolution=costmap.resolution
        )
        walls.append(time.perf_counter() - t0)
    assert result is not None

    start, goal, people = demos[0].start, demos[0].goal, demos[0].people_cells
    solution = mi.solve_policy(
        theta=result.theta, free=free, start=start, goal=goal, people=people, config=config
    )
    rng = np.random.default_rng(seed)
    n_samples = 50 if quick else 200
    sampled = [
        grid_mdp.sample_path(policy=solution.policy, start=start, goal=goal, rng=rng)
        for _ in range(n_samples)
    ]
    person_xy = costmap.cell_centres(people[0])
    start_xy, goal_xy = costmap.cell_centres(start), costmap.cell_centres(goal)

    def grid_props(path: np.ndarray) -> pdm.PathProperties:
        return pdm.path_properties(
            costmap.cell_centres(path), person=person_xy, start=start_xy, goal=goal_xy
        )

    # the same IRL on the first cycle's demonstrations (the robot's straight paths pushed
    # aside): where the real study's k comes from, for the twin's k (issue 17 item 3)
    first = [mi.GridDemo(path=d.grid_path, people=d.people_cells) for d in real.cycle("passing_1")]
    first_result = mi.maxent_irl(
        free=free, demos=first, config=config, resolution=costmap.resolution
    )
    pub = np.array(mi.PUBLISHED_PASSING_2)
    section = {
        "params_passing_1": dict(zip(mi.PARAM_NAMES, map(float, first_result.theta), strict=True)),
        "params": dict(zip(mi.PARAM_NAMES, map(float, result.theta), strict=True)),
        "params_published": PUBLISHED["params"],
        "params_rel_error": dict(
            zip(mi.PARAM_NAMES, map(float, (result.theta - pub) / np.abs(pub)), strict=True)
        ),
        "params_metric": {
            "step_per_m": result.params.step_per_m,
            "personal_amplitude": result.params.personal_amplitude,
            "personal_width_m": result.params.personal_width_m,
            "sigma_p_per_m2": result.params.sigma_p,
            "deviation_per_m2": result.params.deviation_per_m2,
        },
        "iterations": result.iterations,
        "converged": result.converged,
        "log_likelihood": float(result.log_likelihood[-1]),
        "wall_s": float(np.median(walls)),
        "wall_s_runs": [float(w) for w in walls],
        "n_demos": len(demos),
        "paths": {
            "demos": _summary([pdm.demo_properties(d, costmap) for d in demos]),
            "demos_grid": _summary([grid_props(d.grid_path) for d in demos]),
            "learned": _summary([grid_props(p) for p in sampled]),
        },
        "paths_note": (
            "demos: recorded robot positions (the README's figures); demos_grid: the same "
            "demonstrations as 8-connected cell paths; learned: cell paths sampled from the "
            f"learned policy (seed {seed}, {n_samples} samples). Distances to the person's cell "
            "centre, area to the straight start-goal line; std over paths (ddof 0)."
        ),
    }
    plot = _plot_real(
        out=out,
        costmap=costmap,
        demos=demos,
        solution=solution,
        sampled=sampled,
        theta=result.theta,
        people=people,
        goal=goal,
    )
    section["plot"] = (
        str(plot.relative_to(out.parent)) if plot.is_relative_to(out.parent) else str(plot)
    )
    _print_real(section)
    return section


def _plot_real(
    *,
    out: Path,
    costmap: pdm.Costmap,
    demos,
    solution: mi.PolicySolution,
    sampled: list[np.ndarray],
    theta: np.ndarray,
    people: np.ndarray,
    goal: tuple[int, int],
) -> Path:
    """Fig. 5.12 style: state reward with the nominal path, visitation with demos and samples."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x0, y0 = costmap.origin
    nx, ny = costmap.shape
    extent = (x0, x0 + nx * costmap.resolution, y0, y0 + ny * costmap.resolution)
    obstacles = np.where(~costmap.free(), 1.0, np.nan)
    fig, axes = plt.subplots(2, 1, figsize=(10, 8.5), constrained_layout=True)

    ax = axes[0]
    im = ax.imshow(solution.state_reward.T, origin="lower", extent=extent, cmap="viridis")
    ax.imshow(obstacles.T, origin="lower", extent=extent, cmap="Greys", vmin=0, vmax=1.5)
    nominal = costmap.cell_centres(np.argwhere(solution.nominal))
    ax.plot(nominal[:, 0], nominal[:, 1], "w.", ms=3, label="nominal path cells")
    fig.colorbar(im, ax=ax, label="state reward r_p + r_d")
    c, a, w, k = theta
    ax.set_title(f"learned state reward (c={c:.3f}, A={a:.3f}, w={w:.3f} cells, k={k:.3f})")

    ax = axes[1]
    visits = np.where(costmap.free(), solution.visitation, np.nan)
    im = ax.imshow(
        visits.T,
        origin="lower",
        extent=extent,
        cmap="magma",
        norm=matplotlib.colors.PowerNorm(gamma=0.5, vmin=0.0, vmax=1.0),
    )
    ax.imshow(obstacles.T, origin="lower", extent=extent, cmap="Greys", vmin=0, vmax=1.5)
    for i, path in enumerate(sampled[:20]):
        xy = costmap.cell_centres(path)
        ax.plot(
            xy[:, 0],
            xy[:, 1],
            color="tab:cyan",
            lw=0.8,
            alpha=0.6,
            label="sampled from learned policy" if i == 0 else None,
        )
    for i, demo in enumerate(demos):
        ax.plot(
            demo.world_xy[:, 0],
            demo.world_xy[:, 1],
            color="lime",
            lw=0.8,
            label="passing_2 demonstrations" if i == 0 else None,
        )
    fig.colorbar(im, ax=ax, label="expected visits")
    ax.set_title("propagated policy (state visitation) from the start")

    person = costmap.cell_centres(people)
    goal_xy = costmap.cell_centres(goal)
    for ax in axes:
        ax.plot(person[:, 0], person[:, 1], "r*", ms=14, label="person")
        ax.plot(*goal_xy, "wX", ms=10, label="goal")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_xlim(x0 + 0.5, extent[1] - 0.5)
        ax.set_ylim(-2.0, 2.4)
    axes[1].legend(loc="lower left", fontsize=8)
    path = out / "social_navigation_real.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _print_real(section: dict) -> None:
    print("\n== real passing_2 demonstrations: MaxEnt IRL (published settings) ==")
    print(f"{'quantity':<28}{'published/thesis':>20}{'ours':>20}")
    for name in mi.PARAM_NAMES:
        ours, ref = section["params"][name], section["params_published"][name]
        rel = 100 * section["params_rel_error"][name]
        print(f"{'param ' + name:<28}{ref:>20.4f}{ours:>14.4f} ({rel:+.3f}%)")
    print(f"{'iterations':<28}{'~' + str(PUBLISHED['iterations']):>20}{section['iterations']:>20}")
    first = ", ".join(f"{k} {v:.3f}" for k, v in section["params_passing_1"].items())
    print(f"{'passing_1 (first cycle)':<28}{'-':>20}   {first}")
    print(
        f"{'wall time [s]':<28}{'< 120 (thesis)':>20}{section['wall_s']:>20.3f}"
        f"   target <= {TARGET_WALL_S}"
    )
    print(
        f"\n{'path property (mean ± std)':<28}{'README demos':>16}{'our demos':>16}"
        f"{'demos (grid)':>16}{'learned':>16}"
    )
    for name, (mean, std) in PUBLISHED["demos"].items():
        cell = f"{mean:.2f} ± {std:.2f}"
        row = f"{name:<28}{cell:>16}"
        for key in ("demos", "demos_grid", "learned"):
            s = section["paths"][key][name]
            cell = f"{s['mean']:.2f} ± {s['std']:.2f}"
            row += f"{cell:>16}"
        print(row)


# --- twin: simulated participants, interaction cycles (Sec. 5.5.3-5.5.4) ------------------------
TWIN_TARGET_MIN_DIST_ERROR_M = 0.1  # m, learned mean minimum passing distance error
#: The real study's path-deviation weight k: the published result on passing_2 (Sec. 5.5.4).
REAL_K = mi.PUBLISHED_PASSING_2[3]
#: The thesis' pushes lie between 0 and about 50 N (Sec. 3.5.1); the simulated hands' p95 target.
THESIS_PUSH_MAX_N = MAX_PUSH_FORCE


def k_matches_real(k: float, min_dist_error_m: float) -> bool:
    """Whether a twin study's k is the real study's finding: negative, within a factor of 2 of
    :data:`REAL_K`, and learned from runs whose passing distance meets its target (a k from
    runs that miss it is not a finding; pure)."""
    return REAL_K * 2 <= k <= REAL_K / 2 and min_dist_error_m <= TWIN_TARGET_MIN_DIST_ERROR_M


def twin_participant(job: tuple) -> object:
    """One simulated participant of the twin study (a shard): cycles 1 and 2 and their IRL in a
    hallway scene of its own (push runs do not depend on their order, so this is the result the
    shared scene of a serial run gives). The job: participant, the scene's first participant,
    seed, learned paths, IRL iterations and, optionally, the force source (default ``"ft"``)."""
    from canny_twin.scenes import hallway, passing
    from canny_twin.studies import interaction as social

    participant, first, seed, n_learned, max_iterations, *rest = job
    force_source = rest[0] if rest else "ft"  # the study's F/T path unless a job names one
    scene = passing.HallwayScene(hallway.layout(), [first])
    return social.run_participant(participant, seed=seed, scene=scene, n_learned=n_learned,
                                  max_iterations=max_iterations,
                                  force_source=force_source)  # fmt: skip


def run_twin(
    *, data: Path | None, quick: bool, seed: int, out: Path, write_replay=None,
    backend: Backend | None = None,
) -> dict:  # fmt: skip
    """Cycles 1 and 2 with pushes and IRL per simulated participant; Fig. 5.11 properties of the
    cycle-2 pushed paths, learned-policy paths, preferred paths and obstacle avoidance; the error
    of the learned minimum passing distance against each person's true preference; a combined
    model on all cycle-2 demonstrations for the Fig. 5.12/5.13 heatmaps.

    ``write_replay`` writes the rerun replay of the first participant (the caller passes
    :func:`canny_twin.replay.push.write_push_replay`: a study imports no replay); without it,
    the section says the replay was skipped. Each participant is a shard on ``backend``
    (default: one after another in this process)."""
    from canny_twin.scenes import hallway, passing
    from canny_twin.scenes import people as people_model
    from canny_twin.studies import interaction as social

    t0 = time.perf_counter()
    population = people_model.study_population()[: 4 if quick else None]
    lay = hallway.layout()
    scene = passing.HallwayScene(lay, [population[0]])
    jobs = [
        (p, population[0], seed + k, 10 if quick else 30, 150 if quick else 500)
        for k, p in enumerate(population)
    ]
    done = dict(run_shards(twin_participant, jobs, backend or Backend(workers=1)))
    results = [done[k] for k in range(len(jobs))]
    props = _twin_path_props(results, lay)
    # the combined model of Fig. 5.12: one IRL run on the cycle-2 demonstrations of everyone
    t_comb = time.perf_counter()
    combined = social.combined_irl(scene.free, results, np.array(lay.people_cells))
    combined_s = time.perf_counter() - t_comb
    section = _twin_section(results, props, combined, combined_s, t0)
    section["plot"] = str(_plot_twin(out=out, theta=combined.theta).name)
    section["plot_paths"] = str(_plot_twin_paths(out=out, paths=section["paths"]).name)
    if write_replay is None:
        section["replay"] = "skipped: no replay writer given"
    else:
        try:
            rrd = write_replay(out / "social_navigation_push.rrd", participant=0, seed=seed,
                               result=results[0])  # fmt: skip
            section["replay"] = str(rrd.name)
        except ImportError as exc:  # rerun missing: the benchmark still runs
            section["replay"] = f"skipped: {exc}"
    _print_twin(section)
    return section


def _twin_path_props(results: list, lay) -> dict[str, list[pdm.PathProperties]]:
    """Fig. 5.11's path properties of every participant's pushed, learned and preferred paths,
    and of obstacle avoidance alone."""
    from canny_twin.scenes import hallway, passing
    from canny_twin.studies import interaction as social

    props: dict[str, list[pdm.PathProperties]] = {
        "cycle2": [], "learned": [], "learned_mode": [], "learned_cells": [], "preferred": [],
        "obstacle": [],
    }  # fmt: skip
    for r in results:
        props["cycle2"] += [social.path_props(rec.xy, lay) for rec in r.cycle2]
        props["learned"] += [
            social.path_props(passing.grid_to_world_path(c), lay) for c in r.learned_paths
        ]
        props["learned_cells"] += [
            social.path_props(hallway.cell_centre(c), lay) for c in r.learned_paths
        ]
        props["learned_mode"].append(
            social.path_props(passing.grid_to_world_path(r.learned_mode), lay)
        )
        props["preferred"].append(social.path_props(r.preferred_xy, lay))
    props["obstacle"].append(social.path_props(hallway.cell_centre(results[0].obstacle_cells), lay))
    return props


def force_stats(forces: list[np.ndarray]) -> dict:
    """p50, p95 and max of the hands' planar force magnitude over the samples in contact
    (|F| > 0.5 N, the scene's contact test), N (pure)."""
    f = np.concatenate([np.linalg.norm(np.reshape(x, (-1, 2)), axis=1) for x in forces])
    f = f[f > 0.5]
    if f.size == 0:
        return {"p50": None, "p95": None, "max": None, "samples": 0}
    return {
        "p50": float(np.percentile(f, 50)),
        "p95": float(np.percentile(f, 95)),
        "max": float(f.max()),
        "samples": int(f.size),
    }


def reaction_stats(records: list) -> dict:
    """What the robot yielded to (the F of v_c = k F, ``PassRecord.reaction``) beside the hands'
    force, over the runs' samples (pure): ``impulse_over_hand``, the sum of |F| over the sum of
    |hand| (1 for a source that feels the hands alone); ``impulse_without_hand_pct``, the share
    of the sum of |F| in samples no hand touches (|hand| <= ``people.TOUCH_N``), which is what
    the robot yielded to of its own motion: the F/T path's reading of a base that brakes its own
    yield holds on after the hand lets go."""
    if any(r.reaction is None for r in records):
        raise ValueError("a record has no reaction: made by passing.run_pass before c4d3f75?")
    reaction = np.concatenate([np.linalg.norm(np.reshape(r.reaction, (-1, 2)), axis=1)
                               for r in records])  # fmt: skip
    hand = np.concatenate([np.linalg.norm(np.reshape(r.force, (-1, 2)), axis=1) for r in records])
    if reaction.shape != hand.shape:
        raise ValueError(f"{reaction.size} reaction samples against {hand.size} hand samples")
    total, hand_total = float(reaction.sum()), float(hand.sum())
    return {
        "impulse_over_hand": total / hand_total if hand_total > 0 else None,
        "impulse_without_hand_pct": 100.0 * float(reaction[hand <= TOUCH_N].sum()) / total
        if total > 0
        else None,
    }


def _twin_section(results: list, props: dict, combined, combined_s: float, t0: float) -> dict:
    """The twin section of the results: errors, pushes, path summaries, IRL and participants."""
    errors = [r.learned_min_dist - r.participant.preferred_distance_m for r in results]
    mode_errors = [r.learned_mode_min_dist - r.participant.preferred_distance_m for r in results]
    pushes1 = [rec.pushes for r in results for rec in r.cycle1]
    pushes2 = [rec.pushes for r in results for rec in r.cycle2]
    section = {
        "n_participants": len(results),
        "min_dist_error_m": float(np.mean(np.abs(errors))),
        "min_dist_bias_m": float(np.mean(errors)),
        "mode_min_dist_error_m": float(np.mean(np.abs(mode_errors))),
        "mean_learned_min_dist_m": float(np.mean([r.learned_min_dist for r in results])),
        "mean_true_preferred_m": float(
            np.mean([r.participant.preferred_distance_m for r in results])
        ),
        "pushes": {"cycle1": float(np.mean(pushes1)), "cycle2": float(np.mean(pushes2))},
        # the people's hands on the shell (thesis Sec. 3.5.1: pushes of 0-50 N), both cycles
        "push_force_n": force_stats([rec.force for r in results for rec in r.cycle1 + r.cycle2]),
        "tipped": float(np.mean([rec.tipped for r in results for rec in r.cycle1 + r.cycle2])),
        # the path-deviation weight k after cycle 2 (real: -0.87, one IRL on everyone's
        # passing_2): of the same fit on everyone's cycle 2, and each participant's own
        "k_combined": float(combined.theta[-1]),
        "k_mean": float(np.mean([r.theta2[-1] for r in results])),
        "k_median": float(np.median([r.theta2[-1] for r in results])),
        "reached": {
            "cycle1": float(np.mean([rec.reached for r in results for rec in r.cycle1])),
            "cycle2": float(np.mean([rec.reached for r in results for rec in r.cycle2])),
        },
        "paths": {k: _summary(v) for k, v in props.items()},
        "paths_note": (
            "cycle2: recorded robot positions of the pushed cycle-2 runs; learned: paths "
            "sampled from each person's final policy (Eq. 5.16, as the path replay of Sec. "
            "5.5.4), smoothed like the paths the robot executes (3-cell moving average, "
            "interaction.grid_to_world_path); learned_cells: the same samples as raw cell "
            "centres (their 8-connected zigzag adds length); learned_mode: the policy's most "
            "likely path; preferred: the person's own path; obstacle: people as 0.55 m "
            "obstacles. min_dist_error_m uses 'learned'."
        ),
        "irl_iterations": {
            "cycle1_mean": float(np.mean([r.irl_iterations[0] for r in results])),
            "cycle2_mean": float(np.mean([r.irl_iterations[1] for r in results])),
            "max": int(max(max(r.irl_iterations) for r in results)),
        },
        "combined": {
            "theta": [float(x) for x in combined.theta],
            "iterations": combined.iterations,
            "wall_s": combined_s,
            "n_demos": 2 * len(results),
        },
        "per_participant": [
            {
                "id": r.participant.id,
                "true_preferred_m": r.participant.preferred_distance_m,
                "learned_min_dist_m": r.learned_min_dist,
                "learned_mode_min_dist_m": r.learned_mode_min_dist,
                "pushes_cycle1": [rec.pushes for rec in r.cycle1],
                "pushes_cycle2": [rec.pushes for rec in r.cycle2],
                "theta_cycle2": [float(x) for x in r.theta2],
                "irl_iterations": list(r.irl_iterations),
            }
            for r in results
        ],
        "wall_s": time.perf_counter() - t0,
        "targets": {
            "min_dist_error_m": TWIN_TARGET_MIN_DIST_ERROR_M,
            "pushes": "cycle2 < cycle1",
        },
    }
    return section


def _print_twin(section: dict) -> None:
    print("\n== twin: simulated participants, force-feedback cycles ==")
    print(
        f"participants {section['n_participants']}; learned min distance error "
        f"{section['min_dist_error_m']:.3f} m (target <= {TWIN_TARGET_MIN_DIST_ERROR_M}); "
        f"most likely path {section['mode_min_dist_error_m']:.3f} m"
    )
    print(
        f"pushes per run: cycle 1 {section['pushes']['cycle1']:.2f}, "
        f"cycle 2 {section['pushes']['cycle2']:.2f}; IRL iterations {section['irl_iterations']}"
    )
    th = section["combined"]["theta"]
    met = "met" if k_matches_real(section["k_combined"], section["min_dist_error_m"]) else "missed"
    print(
        f"path-deviation weight k: {section['k_combined']:.2f} from everyone's cycle 2 "
        f"(real passing_2: {REAL_K:.2f}; target within 2x: {met}); per participant mean "
        f"{section['k_mean']:.2f}, median {section['k_median']:.2f}; combined (c, A, w, k) "
        f"({', '.join(f'{x:.2f}' for x in th)}), real {mi.PUBLISHED_PASSING_2}"
    )
    for key, summ in section["paths"].items():
        print(
            f"{key:<14}"
            + "".join(f"  {n} {summ[n]['mean']:.2f} ± {summ[n]['std']:.2f}" for n in summ)
        )
    print(f"twin wall time {section['wall_s']:.1f} s")


def _plot_twin(*, out: Path, theta: np.ndarray) -> Path:
    """Fig. 5.12/5.13: propagated policy (state visitation) and state reward of the combined
    model in the study hallway, with two people and in the narrowed corridor."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from canny_twin.scenes import hallway

    fig, axes = plt.subplots(3, 2, figsize=(16, 9), constrained_layout=True)
    x0, y0 = hallway.GRID_ORIGIN
    extent = (x0, x0 + hallway.GRID_SHAPE[0] * hallway.GRID_RESOLUTION, y0,
              y0 + hallway.GRID_SHAPE[1] * hallway.GRID_RESOLUTION)  # fmt: skip
    for row, variant in zip(axes, hallway.VARIANTS, strict=True):
        lay = hallway.layout(variant)
        free = hallway.hallway_grid(lay)
        sol = mi.solve_policy(theta=theta, free=free, start=lay.start_cell,
                              goal=lay.goal_cell, people=np.array(lay.people_cells))  # fmt: skip
        walls = np.where(free, np.nan, 1.0).T
        visits = np.where(free, sol.visitation, np.nan)
        im = row[0].imshow(visits.T, origin="lower", extent=extent, cmap="magma",
                           norm=matplotlib.colors.PowerNorm(gamma=0.5, vmin=0, vmax=1))  # fmt: skip
        fig.colorbar(im, ax=row[0], label="expected visits")
        row[0].set_title(f"{variant}: propagated policy")
        im = row[1].imshow(sol.state_reward.T, origin="lower", extent=extent, cmap="viridis")
        nominal = hallway.cell_centre(np.argwhere(sol.nominal))
        row[1].plot(nominal[:, 0], nominal[:, 1], "w.", ms=2)
        fig.colorbar(im, ax=row[1], label="state reward r_p + r_d")
        row[1].set_title(f"{variant}: state reward, nominal path (white)")
        for ax in row:
            ax.imshow(walls, origin="lower", extent=extent, cmap="Greys", vmin=0, vmax=1.5)
            ppl = lay.people_xy
            ax.plot(ppl[:, 0], ppl[:, 1], "c*", ms=12)
            ax.plot(*lay.goal_xy, "wX", ms=8)
            ax.set_xlabel("x [m]")
            ax.set_ylabel("y [m]")
    fig.suptitle(f"twin combined model on all cycle-2 demonstrations, (c, A, w, k) = "
                 f"{np.round(theta, 3).tolist()}")  # fmt: skip
    path = out / "social_navigation_twin.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def _plot_twin_paths(*, out: Path, paths: dict) -> Path:
    """Fig. 5.11 for the population: mean ± std of length, minimum distance and area."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = ("cycle2", "learned", "preferred", "obstacle")
    labels = ("pushed (cycle 2)", "learned", "preferred", "obstacle only")
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.8), constrained_layout=True)
    for ax, (name, unit) in zip(axes, (("length_m", "m"), ("min_dist_m", "m"),
                                       ("area_m2", "m²")), strict=True):  # fmt: skip
        means = [paths[k][name]["mean"] for k in keys]
        stds = [paths[k][name]["std"] for k in keys]
        ax.bar(range(len(keys)), means, yerr=stds, capsize=4,
               color=["tab:blue", "tab:orange", "tab:green", "tab:gray"])  # fmt: skip
        ax.set_xticks(range(len(keys)), labels, rotation=20)
        ax.set_ylabel(f"{name} [{unit}]")
    fig.suptitle("twin path properties (Fig. 5.11): mean ± std over the population")
    path = out / "social_navigation_twin_paths.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


# --- ppo: Stable-Baselines3 PPO on CannyPush-v0 against the IRL policy ---------------------------
def _push_metrics(env, policy, *, episodes: int, seed: int) -> dict:
    """Mean min. distance to the person, pushes, success and return over ``episodes``."""
    rows = []
    for ep in range(episodes):
        obs, _ = env.reset(seed=seed + ep)
        done, ret, info = False, 0.0, {}
        while not done:
            obs, r, term, trunc, info = env.step(policy(obs, env))
            ret += r
            done = term or trunc
        rows.append((info["min_person_distance"], info["pushes"], info["is_success"], ret))
    arr = np.array(rows, dtype=float)
    return {
        "min_dist_m": float(arr[:, 0].mean()),
        "pushes": float(arr[:, 1].mean()),
        "success": float(arr[:, 2].mean()),
        "return": float(arr[:, 3].mean()),
        "episodes": episodes,
    }


def _register_push_env() -> None:
    """CannyPush-v0 with the PPO section's 2,000-step episodes (its training and evaluation)."""
    from canny_twin.envs import EnvRegistration, register_envs

    register_envs([EnvRegistration("CannyPush-v0", "canny_twin.envs.push:CannyPushEnv",
                                   max_episode_steps=2000)])  # fmt: skip


PPO_MODEL = "push_ppo"  # the shipped PPO baseline (models/push_ppo.pt)
PPO_SHIP_COMMAND = "python benchmarks/social_navigation.py --sections ppo --ship"
PPO_EVAL_SEED = 5000  # the main job's fresh episodes of the shipped policy (training: 0, 1000)


def evaluate_shipped_ppo(episodes: int = 3, seed: int = PPO_EVAL_SEED) -> dict:
    """The shipped PPO baseline (checksum verified, weights only) on fresh CannyPush-v0
    episodes: min. distance, pushes, success, return (:func:`_push_metrics`)."""
    import gymnasium as gym

    from canny_twin.data import shipped
    from canny_twin.learners.push_policy import load_policy

    policy = load_policy(shipped.verified_file(PPO_MODEL))
    _register_push_env()
    env = gym.make("CannyPush-v0", participant=0)
    try:
        return _push_metrics(env, lambda o, e: policy.act(o), episodes=episodes, seed=seed)
    finally:
        env.close()


def run_ppo(*, data: Path | None, quick: bool, seed: int, out: Path, ship: bool = False) -> dict:
    """PPO after a fixed budget on CannyPush-v0 versus following the IRL policy's path;
    ``ship``: publish the trained policy as ``models/push_ppo.pt`` with its manifest (a full
    run only: a quick budget's policy is not the baseline)."""
    import gymnasium as gym
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from canny_twin.scenes import hallway, navigation, passing
    from canny_twin.studies import interaction as social

    _register_push_env()
    # about 500 steps/s on the shared 2-core machine: 150k steps is about 5 minutes
    budget = 20_000 if quick else 150_000
    episodes = 3 if quick else 10
    gamma = 0.995
    torch.set_num_threads(1)
    t0 = time.perf_counter()
    train_env = VecNormalize(
        DummyVecEnv([lambda: gym.make("CannyPush-v0", participant=0)]),
        norm_obs=True, norm_reward=True, clip_obs=10.0, gamma=gamma,
    )  # fmt: skip
    train_env.seed(seed)
    model = PPO("MlpPolicy", train_env, seed=seed, n_steps=1024, batch_size=256, gamma=gamma,
                verbose=0, device="cpu")  # fmt: skip
    model.learn(total_timesteps=budget)
    train_s = time.perf_counter() - t0
    train_env.training = False
    env = gym.make("CannyPush-v0", participant=0)
    ppo = _push_metrics(
        env, lambda o, e: model.predict(train_env.normalize_obs(o), deterministic=True)[0],
        episodes=episodes, seed=seed + 1000,
    )  # fmt: skip
    # the IRL policy: a path sampled from the participant's learned cycle-2 reward, followed
    # by the path follower (v_n as the action; the env adds the pushes' v_c)
    participant = env.unwrapped.participants[0]
    res = social.run_participant(participant, seed=seed, n_learned=episodes,
                            max_iterations=150 if quick else 500)  # fmt: skip
    paths = iter([passing.grid_to_world_path(c) for c in res.learned_paths] * 2)
    state: dict = {}

    def irl_policy(obs: np.ndarray, e) -> np.ndarray:
        twin = e.unwrapped.twin
        if twin.data.time < 1.5 * twin.control_dt or "f" not in state:
            start = twin.base_pose()[:2]
            path = next(paths)
            state["f"] = navigation.PathFollower(np.vstack([start, path[1:]]))
        pose = twin.base_pose()
        return navigation.navigation_twist(state["f"].velocity(pose[:2]), yaw=pose[2],
                                  yaw_ref=passing.ROBOT_YAW)  # fmt: skip

    irl = _push_metrics(env, irl_policy, episodes=episodes, seed=seed + 1000)
    env.close()
    section = {
        "budget_steps": budget,
        "train_wall_s": train_s,
        "train_steps_per_s": budget / train_s,
        "setup": "PPO MlpPolicy, n_steps 1024, batch 256, gamma 0.995, VecNormalize (obs and "
        "reward), participant p00; IRL policy: the path follower on paths sampled from p00's "
        "cycle-2 reward; both evaluated on the same seeds, deterministic PPO actions",
        "ppo": ppo,
        "irl_policy": irl,
        "true_preferred_m": participant.preferred_distance_m,
        "participant": participant.id,
        "hallway_start": list(hallway.START_CELL),
    }
    print("\n== PPO vs IRL policy on CannyPush-v0 ==")
    for key in ("min_dist_m", "pushes", "success", "return"):
        print(f"{key:<12} ppo {ppo[key]:>8.3f}   irl_policy {irl[key]:>8.3f}")
    if ship:
        section["shipped"] = str(_ship_ppo(model, train_env, section, seed=seed))
    return section


def _ship_ppo(model, train_env, section: dict, *, seed: int) -> Path:
    """Publish the trained PPO policy (weights-only checkpoint, :mod:`learners.push_policy`)."""
    import tempfile

    from canny_twin.data import shipped
    from canny_twin.learners.push_policy import save_policy

    with tempfile.TemporaryDirectory() as tmp:
        src = save_policy(model, train_env, Path(tmp) / f"{PPO_MODEL}.pt")
        manifest = shipped.publish(
            PPO_MODEL, src, kind="push_ppo",
            description="PPO baseline of CannyPush-v0 (SB3 MlpPolicy behind VecNormalize), "
            f"participant {section['participant']}, {section['budget_steps']} steps",
            command=PPO_SHIP_COMMAND,
            data={"env": "CannyPush-v0", "participant": section["participant"], "seed": seed,
                  "budget_steps": section["budget_steps"]},
            figures={k: section["ppo"][k] for k in ("min_dist_m", "pushes", "success", "return")},
        )  # fmt: skip
    print(f"shipped the PPO policy: {manifest}")
    return manifest


#: Benchmark sections in run order; each returns the JSON object stored under its name.
SECTIONS = {"real": run_real, "twin": run_twin, "ppo": run_ppo}


def main(argv: list[str] | None = None, *, write_replay=None) -> int:
    """The benchmark's command line (``benchmarks/social_navigation.py``); exit code 0.
    ``write_replay``: the twin section's push replay writer (:func:`run_twin`)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats and samples")
    parser.add_argument(
        "--data",
        type=Path,
        default=None,
        help=f"passing_demos.json (default: ${pdm.ENV_VAR} or ../shared/data)",
    )
    parser.add_argument("--out", type=Path, default=REPO / "results", help="output folder")
    parser.add_argument("--seed", type=int, default=0, help="seed of the path sampling")
    parser.add_argument("--sections", nargs="+", choices=list(SECTIONS), default=list(SECTIONS))
    ship_help = f"with the ppo section: publish the policy as models/{PPO_MODEL}.pt"
    parser.add_argument("--ship", action="store_true", help=ship_help)
    add_backend_arguments(parser)  # the twin study's participants are its shards
    args = parser.parse_args(argv)
    if args.ship and (args.quick or "ppo" not in args.sections):
        parser.error("--ship publishes the full ppo section's policy: drop --quick, keep ppo")
    backend = backend_from_args(parser, args)

    args.out.mkdir(parents=True, exist_ok=True)
    payload: dict = {
        "meta": {
            "quick": args.quick,
            "seed": args.seed,
            "python": platform.python_version(),
            "numpy": np.__version__,
            "machine": platform.machine(),
            "cpus": os.cpu_count(),
        }
    }
    target = args.out / "social_navigation.json"
    if set(args.sections) != set(SECTIONS) and target.exists():
        # a run of some sections keeps the others' last results (their own meta stays with them)
        previous = json.loads(target.read_text())
        owner = {k: k for k in SECTIONS} | {"irl_policy": "ppo"}  # top-level key -> section
        kept = {k: v for k, v in previous.items() if k in owner and owner[k] not in args.sections}
        payload.update(kept)
        payload["meta"]["sections_kept_from_earlier_runs"] = sorted(kept)
    for name in args.sections:
        extra = {"write_replay": write_replay, "backend": backend} if name == "twin" else {}
        if name == "ppo":
            extra = {"ship": args.ship}
        payload[name] = SECTIONS[name](
            data=args.data, quick=args.quick, seed=args.seed, out=args.out, **extra
        )
        payload[name]["quick"] = args.quick
        payload[name]["provenance"] = provenance()
        if name == "ppo":  # keys ppo.<metric> and irl_policy.<metric>
            section = payload["ppo"]
            payload["irl_policy"] = section.pop("irl_policy")
            section.update(section.pop("ppo"))
    write_json(target, payload, sort_keys=False)  # atomic: never a file that looks complete
    print(f"\nwrote {args.out / 'social_navigation.json'}")
    return 0
