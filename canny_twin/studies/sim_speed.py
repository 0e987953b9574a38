"""Simulation speed of the Canny twin, and what its 50 Hz control loop keeps of raw physics.

Writes ``results/sim_speed.json`` and ``results/sim_speed.png``:

- ``mj_steps_per_s_free``: bare ``mj_step`` while the robot drives on vinyl (wheel contacts only),
  summed over one simulation per CPU core (``threads``; MuJoCo releases the GIL in mj_step, as
  data generation with one environment per core does);
- ``mj_steps_per_s_contact``: the same while the robot pushes its shell against a wall (wheel and
  shell contacts), the target is >= 1e5 on the 2-core CI machine;
- ``per_thread``: both rates on a single thread;
- ``control_loop_fraction_of_raw``: throughput of the twin's control step (command checked and
  limited, wheel kinematics, FRAME_SKIP physics steps, F/T and IMU read with noise) over bare
  ``mj_step(nstep=FRAME_SKIP)`` on the same model, measured interleaved in one run;
- ``ant_v5_fraction_of_raw``: the same ratio for Gymnasium's ``Ant-v5`` (``env.step`` against
  ``mj_step(nstep=frame_skip)`` on its model), the reference wrapper (about 0.8);
- ``per_floor``: free-driving physics steps per second on each floor preset.

Run: ``python benchmarks/sim_speed.py [--quick]``.
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import platform
import threading
import time
from pathlib import Path

import mujoco
import numpy as np

from canny_twin.provenance import REPO, provenance
from canny_twin.robot import constants as C
from canny_twin.robot.floors import FLOORS
from canny_twin.robot.model import Box
from canny_twin.robot.twin import CannyTwin

RESULTS = REPO / "results"
TARGET_CONTACT_STEPS = 1.0e5
TARGET_FRACTION = 0.90
PUSH_WALL = Box("push_wall", pos=(0.55, 0.0, 0.6), size=(0.05, 1.5, 0.6))


def _raw_rate(twin: CannyTwin, steps: int, repeats: int) -> float:
    """Best-of-``repeats`` physics steps per second of bare mj_step (controls held)."""
    best = 0.0
    for _ in range(repeats):
        start = time.perf_counter()
        mujoco.mj_step(twin.model, twin.data, nstep=steps)
        best = max(best, steps / (time.perf_counter() - start))
    return best


def _machine_rate(twin: CannyTwin, steps: int, repeats: int, threads: int) -> float:
    """Best-of-``repeats`` physics steps per second summed over ``threads`` simulations stepped
    in parallel threads, each with its own copy of the data (same model)."""
    datas = [copy.copy(twin.data) for _ in range(threads)]
    best = 0.0
    for _ in range(repeats):
        workers = [
            threading.Thread(target=mujoco.mj_step, args=(twin.model, d), kwargs={"nstep": steps})
            for d in datas
        ]
        start = time.perf_counter()
        for worker in workers:
            worker.start()
        for worker in workers:
            worker.join()
        best = max(best, threads * steps / (time.perf_counter() - start))
    return best


def _driving_twin(floor: str, *, wall: bool) -> CannyTwin:
    twin = CannyTwin(floor=floor, obstacles=[PUSH_WALL] if wall else (), seed=0)
    command = np.array([0.3, 0.0, 0.0]) if wall else np.array([0.4, 0.0, 0.3])
    for _ in range(round(2.0 * C.CONTROL_HZ)):  # reach the wall / steady driving
        twin.step(command)
    if wall:  # then press with a steady push of about 50 N (servo error 0.02 m/s)
        for _ in range(round(1.0 * C.CONTROL_HZ)):
            twin.step(np.array([0.02, 0.0, 0.0]))
    return twin


def contact_twin() -> CannyTwin:
    """The robot pressing its shell against a wall with a steady push (checked)."""
    twin = _driving_twin("vinyl", wall=True)
    shell = twin.ids.shell_geom
    touching = sum(shell in (c.geom1, c.geom2) for c in twin.data.contact[: twin.data.ncon])
    if touching == 0:
        raise RuntimeError("benchmark set-up error: the shell does not touch the wall")
    return twin


def twin_fraction(control_steps: int, rounds: int) -> dict[str, float]:
    """Interleaved rounds of the twin's control step and of bare mj_step(nstep=FRAME_SKIP)."""
    twin = _driving_twin("vinyl", wall=False)
    command = np.array([0.4, 0.0, 0.3])
    m, d = twin.model, twin.data
    loop, raw = [], []
    for _ in range(rounds):
        start = time.perf_counter()
        for _ in range(control_steps):
            twin.step(command)
            twin.read()
        loop.append(time.perf_counter() - start)
        start = time.perf_counter()
        for _ in range(control_steps):
            mujoco.mj_step(m, d, nstep=C.FRAME_SKIP)
        raw.append(time.perf_counter() - start)
    loop_t, raw_t = float(np.median(loop)), float(np.median(raw))
    return {
        "fraction": _median_ratio(raw, loop),
        "control_steps_per_s": control_steps / loop_t,
        "raw_control_steps_per_s": control_steps / raw_t,
        "python_overhead_us": (loop_t - raw_t) / control_steps * 1e6,
    }


def _median_ratio(raw: list[float], loop: list[float]) -> float:
    """Median over rounds of raw time / loop time: each ratio compares two blocks run back to
    back, so slow drifts of a shared machine cancel."""
    return float(np.median(np.asarray(raw) / np.asarray(loop)))


def ant_fraction(control_steps: int, rounds: int) -> dict[str, float]:
    """The same interleaved ratio for Gymnasium's Ant-v5 wrapper."""
    import gymnasium as gym

    env = gym.make("Ant-v5").unwrapped
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1.0, 1.0, (control_steps, env.action_space.shape[0]))
    m, d = env.model, env.data
    loop, raw = [], []
    for _ in range(rounds):
        start = time.perf_counter()
        for action in actions:
            _, _, terminated, _, _ = env.step(action)
            if terminated:
                env.reset()
        loop.append(time.perf_counter() - start)
        start = time.perf_counter()
        for action in actions:
            d.ctrl[:] = action
            mujoco.mj_step(m, d, nstep=env.frame_skip)
        raw.append(time.perf_counter() - start)
    env.close()
    return {"fraction": _median_ratio(raw, loop), "frame_skip": int(env.frame_skip)}


def floor_rates(steps: int, repeats: int) -> dict[str, float]:
    """Physics steps per second while driving freely on each floor preset."""
    return {name: _raw_rate(_driving_twin(name, wall=False), steps, repeats) for name in FLOORS}


def plot(results: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
    names = ["free (vinyl)", "contact (vinyl)"] + [f"free ({k})" for k in results["per_floor"]]
    values = [results["mj_steps_per_s_free"], results["mj_steps_per_s_contact"]]
    values += list(results["per_floor"].values())
    ax1.barh(names, values, color="tab:blue")
    ax1.axvline(TARGET_CONTACT_STEPS, color="tab:red", ls="--", label="target in contact")
    ax1.set_xlabel("physics steps per second")
    ax1.legend(loc="lower right")
    fractions = [results["control_loop_fraction_of_raw"], results["ant_v5_fraction_of_raw"]]
    ax2.bar(["Canny twin", "Gymnasium Ant-v5"], fractions, color=["tab:green", "tab:gray"])
    ax2.axhline(TARGET_FRACTION, color="tab:red", ls="--", label="target 0.90")
    ax2.set_ylim(0, 1.05)
    ax2.set_ylabel("control-step throughput / raw mj_step")
    ax2.legend(loc="lower right")
    fig.suptitle(f"simulation speed ({results['machine']['processor']})")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer steps (about 10 s)")
    parser.add_argument("--out", type=Path, default=RESULTS, help="results directory")
    args = parser.parse_args(argv)
    steps, repeats, ctrl_steps, rounds = (
        (20_000, 3, 100, 21) if args.quick else (100_000, 5, 200, 61)
    )
    args.out.mkdir(parents=True, exist_ok=True)

    threads = os.cpu_count() or 1
    free_twin, push_twin = _driving_twin("vinyl", wall=False), contact_twin()
    free_1, contact_1 = _raw_rate(free_twin, steps, repeats), _raw_rate(push_twin, steps, repeats)
    free = _machine_rate(free_twin, steps, repeats, threads)
    contact = _machine_rate(push_twin, steps, repeats, threads)
    ncon = int(push_twin.data.ncon)
    twin = twin_fraction(ctrl_steps, rounds)
    ant = ant_fraction(ctrl_steps, rounds)
    results = {
        "mj_steps_per_s_free": free,
        "mj_steps_per_s_contact": contact,
        "threads": threads,
        "per_thread": {"mj_steps_per_s_free": free_1, "mj_steps_per_s_contact": contact_1},
        "contacts_while_pushing": ncon,
        "control_loop_fraction_of_raw": twin["fraction"],
        "ant_v5_fraction_of_raw": ant["fraction"],
        "control_loop": twin,
        "ant_v5": ant,
        "per_floor": floor_rates(steps // 4, repeats),  # single thread
        "targets": {
            "mj_steps_per_s_contact": TARGET_CONTACT_STEPS,
            "control_loop_fraction_of_raw": TARGET_FRACTION,
        },
        "settings": {
            "quick": args.quick,
            "steps": steps,
            "repeats": repeats,
            "control_steps": ctrl_steps,
            "rounds": rounds,
        },
        "machine": {
            "processor": platform.processor() or platform.machine(),
            "python": platform.python_version(),
            "mujoco": mujoco.__version__,
        },
    }
    results["provenance"] = provenance()
    (args.out / "sim_speed.json").write_text(json.dumps(results, indent=2) + "\n")
    plot(results, args.out / "sim_speed.png")

    print(f"{'figure':34s} {'ours':>12s} {'target':>12s}")
    print(f"{'mj_steps_per_s_free':34s} {free:12.0f}   ({threads} threads; 1 thread {free_1:.0f})")
    print(
        f"{'mj_steps_per_s_contact':34s} {contact:12.0f} {TARGET_CONTACT_STEPS:12.0f}"
        f"   ({threads} threads; 1 thread {contact_1:.0f})"
    )
    print(f"{'control_loop_fraction_of_raw':34s} {twin['fraction']:12.3f} {TARGET_FRACTION:12.2f}")
    print(f"{'ant_v5_fraction_of_raw':34s} {ant['fraction']:12.3f} {'~0.80':>12s}")
    for name, rate in results["per_floor"].items():
        print(f"{'free driving on ' + name:34s} {rate:12.0f}")
    return results
