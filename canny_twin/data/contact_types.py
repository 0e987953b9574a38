"""Labelled contact events (issue 17 item 2): what the robot perceives when it bumps furniture,
when a hand pushes it, when a person leans on it, and when nothing touches it at all.

The thesis names telling these apart as the next step of its whole-body sensing (Ch. 6: "how
different types of contact could be distinguished"). The twin makes the labelled data, with
exact ground truth:

* ``collision``: ``CannyCollision-v0`` in the furnished rooms, driving forward or on arcs
  (0.4 m/s, :mod:`canny_twin.envs.drive_policies`) into the furniture;
* ``push``: ``CannyForce-v0``'s force stick with the presses of the Table 3.1 datasets
  (:class:`~canny_twin.scenes.force_stick.PressConfig`: 4-36 N, rises of 0.15-0.5 s, holds of
  0.3-1.6 s, mostly on the side faces) while the robot stands or is teleoperated;
* ``lean``: the same stick pressing like a person who rests a hand or forearms on the shell
  (:data:`LEAN`): on the top face, downwards with a sideways component of up to 15 degrees
  (thesis Sec. 3.1: "a person leaning against the robot likely causes a force with a sideways
  and downwards component"), rising slowly over 0.8-1.5 s and held for 2.5-5 s at 25-50 N (the
  stick's 50 N cap, :data:`~canny_twin.scenes.force_stick.MAX_PUSH_FORCE`; the timing is the
  twin's assumption: the thesis recorded no leaning);
* ``nothing``: what the robot's own motion makes it perceive -- the violent drives of the
  false-alarm study (spinning, braking, sign flips) in the rooms, and the teleoperation of the
  push and lean episodes between presses.

**Events.** The robot perceives through :class:`~canny_twin.robot.perception.ContactPerception`
(the shipped TDNN) and, as the thesis does, the raw reading. An event starts at the first sample
where the TDNN's |F| exceeds :data:`ONSET_FORCE` or the raw |F| exceeds :data:`RAW_ONSET`
(chapter 4's threshold), outside the previous event's refractory time; its label is the type of
the episode's contact if the ground truth shows one within :data:`LABEL_TOLERANCE` of the onset,
else ``nothing``. The event's window (:data:`WINDOW` samples, :data:`PRE` of them before the
onset) holds the channels of :data:`CHANNELS`: the TDNN's external wrench and p(push), the raw
reading, the IMU, the base's measured twist and the estimate's impact point (zeros and a 0 flag
where there is none).

**Splits.** ``train`` and ``test`` never share a room (collision and nothing episodes: the
thesis' train and test rooms) nor a press draw (push and lean episodes: disjoint seeds, so the
test's "people" press at forces, places, rises and holds never seen in training).

**Format** (``contact_types.h5`` + ``manifest.json`` with its sha256; same seed, same bytes)::

    /windows   float32 (N, WINDOW, len(CHANNELS))
    /label     uint8 (N,)   index into CLASSES
    /split     uint8 (N,)   0 train, 1 test
    /episode   int32 (N,)   the episode the event came from (one id per split and kind)
    /kind      uint8 (N,)   the episode's kind (index into KINDS)
    attrs: format, generator, channels, classes, kinds, config (JSON), seed
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from canny_twin.atomic import atomic_path, folder_lock, write_json
from canny_twin.backends import Backend, run_shards
from canny_twin.provenance import sha256, versions
from canny_twin.robot import constants as C
from canny_twin.robot.contact_events import (  # noqa: F401  (the dataset's names, re-exported)
    CHANNELS,
    CLASSES,
    ONSET_FORCE,
    PRE,
    RAW_ONSET,
    REFRACTORY,
    WINDOW,
    channels,
    onsets,
)
from canny_twin.robot.perception import ContactPerception, TDNNRuntime, shipped_runtime_sha256
from canny_twin.scenes.force_stick import PressConfig
from canny_twin.scenes.rooms import split_seeds

FORMAT = "canny_twin.contact_types/1"
GENERATOR = 1  # version of the episodes and event rules: a file of another is regenerated
KINDS = ("collision", "push", "lean", "nothing")  # episode kinds (a push episode also has
# "nothing" events: its teleoperation between presses)
#: What touches the robot in an episode of each kind (a "nothing" drive in a room that runs into
#: the furniture has collided).
CONTACT_OF = {"collision": "collision", "nothing": "collision", "push": "push", "lean": "lean"}
LABEL_TOLERANCE = 0.2  # s: a ground-truth contact this close to the onset is the event's cause
# CLASSES, CHANNELS, WINDOW, PRE, ONSET_FORCE, RAW_ONSET, REFRACTORY, channels and onsets: the
# robot layer's (canny_twin.robot.contact_events), which an environment detects events with

LEAN = PressConfig(
    idle_s=(1.0, 2.0),
    approach_s=(0.3, 0.6),
    retreat_s=(0.2, 0.4),
    rise_s=(0.8, 1.5),
    hold_s=(2.5, 5.0),
    release_s=(0.5, 1.0),
    peak_force=(25.0, 50.0),
    variation=0.1,
    top_share=1.0,
    cone_deg=15.0,
)
"""A person leaning on the shell: top face, slow rise, long hold (see the module docstring)."""
PUSH = PressConfig()
"""A hand's push: the presses of the Table 3.1 datasets."""
#: Episodes per kind relative to ``ContactTypesConfig.episodes`` (about as many events of each).
EPISODES_PER = {"collision": 4, "push": 1, "lean": 2, "nothing": 1}
COLLISION_POLICIES = ("forward", "turning")
COLLISION_SECONDS = 8.0  # a collision drive's longest run, s (it ends 2 s after its contact)
NOTHING_POLICIES = ("spinning", "braking", "sign_flip")


@dataclass(frozen=True)
class ContactTypesConfig:
    """What a contact-type dataset is generated with (stored in its files)."""

    episodes: int = 60
    """Train episodes of a push or nothing kind; a collision episode ends after its one
    collision and a lean takes long, so those kinds get :data:`EPISODES_PER` times as many, and
    the test split half of each."""
    seconds: float = 20.0
    """Length of a push, lean or nothing episode, s (a collision drive runs at most
    COLLISION_SECONDS of it and ends 2 s after its first contact)."""
    tdnn_runtime: str | None = None
    """A TDNN runtime (.npz) the robot perceives with instead of the shipped one (a comparison,
    e.g. ``TDNNConfig.residual``'s); None, the default, leaves the stored config as before."""

    def __post_init__(self) -> None:
        if not (isinstance(self.episodes, int) and self.episodes >= 2):
            raise ValueError(f"episodes must be an int >= 2, got {self.episodes!r}")
        if not (0.0 < self.seconds <= 120.0):
            raise ValueError(f"seconds must be in (0, 120], got {self.seconds!r}")

    def to_json(self) -> str:
        d = dataclasses.asdict(self)
        if d["tdnn_runtime"] is None:  # the shipped TDNN: the files' bytes stay what they were
            del d["tdnn_runtime"]
        return json.dumps(d, sort_keys=True)


# --- events (pure) ------------------------------------------------------------------------------


def event_label(onset: int, contact: np.ndarray, kind: str, dt: float = 1.0 / C.CONTROL_HZ) -> int:
    """Index into CLASSES: the type of the episode's contacts (:data:`CONTACT_OF`) if the ground
    truth touches within LABEL_TOLERANCE of ``onset``, else ``nothing``."""
    tol = round(LABEL_TOLERANCE / dt)
    touched = bool(np.asarray(contact[max(0, onset - tol) : onset + tol + 1], bool).any())
    return CLASSES.index(CONTACT_OF[kind] if touched else "nothing")


def window(log: np.ndarray, onset: int) -> np.ndarray:
    """Rows ``onset - PRE`` .. ``onset - PRE + WINDOW`` of ``log`` (N, C), the episode's edge
    rows repeated where the window runs past it."""
    idx = np.clip(np.arange(onset - PRE, onset - PRE + WINDOW), 0, len(log) - 1)
    return log[idx]


# --- episodes -------------------------------------------------------------------------------


def _policy_rng(seed: int) -> np.random.Generator:
    return np.random.default_rng([seed & 0xFFFFFFFF, 0xC0_47AC7])


def run_episode(job: tuple) -> dict[str, np.ndarray]:
    """One episode (a shard): ``(kind, split, index, seed, config)`` -> its events' windows,
    labels, and counts. Module-level and deterministic in its job."""
    log, contact, onset = episode(job)
    kind = job[0]
    return {
        "windows": np.array([window(log, k) for k in onset], dtype=np.float32).reshape(
            -1, WINDOW, len(CHANNELS)
        ),
        "label": np.array([event_label(k, contact, kind) for k in onset], dtype=np.uint8),
        "steps": np.int64(len(contact)),
    }


def episode(job: tuple, observer=None) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """Drive one episode of ``job`` (see :func:`run_episode`): its (N, len(CHANNELS)) log, the
    ground-truth contact (N,) and the events' onsets. ``observer``, if given, is told
    ``start(env)`` after the reset and ``step(env, percept, info, ft)`` after every step (a
    replay records through it; it changes nothing of the episode)."""
    import gymnasium as gym

    import canny_twin  # noqa: F401  (registers the ids)
    from canny_twin.envs.drive_policies import make_policy
    from canny_twin.envs.force import TeleopPolicy

    kind, split, index, seed, config = job
    rng = _policy_rng(seed)
    perception = ContactPerception(
        "tdnn" if config.tdnn_runtime is None else TDNNRuntime.load(config.tdnn_runtime)
    )
    rows: dict[str, list] = {"est": [], "p": [], "raw": [], "imu": [], "twist": [], "contact": []}

    def record(env, ft, acc, gyro, twist, info) -> None:
        percept = _log(rows, perception, ft, acc, gyro, twist, info["contact"])
        if observer is not None:
            observer.step(env, percept, info, ft)

    if kind in ("push", "lean"):
        env = gym.make("CannyForce-v0", press=PUSH if kind == "push" else LEAN,
                       max_episode_steps=10**6)  # fmt: skip
        obs, _ = env.reset(seed=seed)
        base = env.unwrapped
        base.motion = bool(rng.random() < 0.7)  # standing or teleoperated, as Table 3.1's sets
        teleop = TeleopPolicy(seed=int(rng.integers(2**31)))
        steps = round(config.seconds * C.CONTROL_HZ)
        perception.update(obs[:6], obs[6:9], obs[9:12])  # the filter starts at rest
        if observer is not None:
            observer.start(base)
        for _ in range(steps):
            obs, _, terminated, _, info = env.step(teleop(base.twin.base_pose()))
            record(base, obs[:6], obs[6:9], obs[9:12], info["twist"], info)
            if terminated:
                break
    else:
        rooms = split_seeds("train" if split == "train" else "test")
        room = int(rooms[index % len(rooms)])
        env = gym.make("CannyCollision-v0", room=room, perception="raw", force_threshold=1e9,
                       max_episode_steps=10**6)  # fmt: skip
        obs, _ = env.reset(seed=seed)
        base = env.unwrapped
        names = COLLISION_POLICIES if kind == "collision" else NOTHING_POLICIES
        policy = make_policy(names[index % len(names)], env.action_space.high, rng)
        seconds = min(COLLISION_SECONDS, config.seconds) if kind == "collision" else config.seconds
        steps = round(seconds * C.CONTROL_HZ)
        perception.update(obs["ft"], obs["imu"][:3], obs["imu"][3:])
        if observer is not None:
            observer.start(base)
        first_contact = None
        for k in range(steps):
            obs, _, terminated, _, info = env.step(policy(k))
            record(base, obs["ft"], obs["imu"][:3], obs["imu"][3:], base.twin.base_twist(), info)
            if info["contact"] and first_contact is None:
                first_contact = k
            if terminated or (first_contact is not None and k - first_contact > 2 * C.CONTROL_HZ):
                break
    env.close()
    arr = {k: np.asarray(v, dtype=np.float64) for k, v in rows.items()}
    log = channels(arr["est"], arr["p"], arr["raw"], arr["imu"], arr["twist"])
    contact = arr["contact"].astype(bool)
    return log, contact, onsets(arr["est"], arr["raw"], contact)


def _log(rows, perception, ft, acc, gyro, twist, contact) -> None:
    percept = perception.update(ft, acc, gyro)
    rows["est"].append(percept.wrench)
    rows["p"].append(percept.p_push)
    rows["raw"].append(np.asarray(ft, float))
    rows["imu"].append(np.r_[acc, gyro])
    rows["twist"].append(np.asarray(twist, float))
    rows["contact"].append(bool(contact))
    return percept


def jobs(config: ContactTypesConfig, seed: int) -> list[tuple]:
    """Every episode's job: kinds x splits (see :attr:`ContactTypesConfig.episodes`), seeds
    disjoint between the splits (the test's press draws are unseen)."""
    out = []
    for s, split in enumerate(("train", "test")):
        base = config.episodes if split == "train" else max(1, config.episodes // 2)
        for k, kind in enumerate(KINDS):
            for i in range(base * EPISODES_PER[kind]):
                episode_seed = (seed * 1_000_003 + s * 100_000 + k * 10_000 + i) & 0x7FFFFFFF
                out.append((kind, split, i, episode_seed, config))
    return out


def generate(
    out: Path,
    config: ContactTypesConfig = ContactTypesConfig(),
    *,
    seed: int = 0,
    backend: Backend | None = None,
    log=print,
) -> Path:
    """Generate the dataset into the folder ``out`` (``contact_types.h5`` + ``manifest.json``);
    returns the file. Same seed and config, same bytes (whatever the backend)."""
    out = Path(out)
    with folder_lock(out):
        t0 = time.perf_counter()
        todo = jobs(config, seed)
        done: dict[int, dict] = {}
        for n, (i, res) in enumerate(run_shards(run_episode, todo, backend), start=1):
            done[i] = res
            if n % max(1, len(todo) // 10) == 0:
                log(f"  {n}/{len(todo)} episodes ({time.perf_counter() - t0:.0f} s)")
        parts = [done[i] for i in range(len(todo))]
        windows = np.concatenate([p["windows"] for p in parts])
        label = np.concatenate([p["label"] for p in parts])
        meta = np.array(
            [(int(j[1] == "test"), j[2], KINDS.index(j[0])) for j, p in zip(todo, parts,
             strict=True) for _ in range(len(p["label"]))], dtype=np.int64,
        ).reshape(-1, 3)  # fmt: skip
        path = out / "contact_types.h5"
        with atomic_path(path) as tmp, h5py.File(tmp, "w", track_order=True) as f:
            f.attrs["format"] = FORMAT
            f.attrs["channels"] = json.dumps(CHANNELS)
            f.attrs["classes"] = json.dumps(CLASSES)
            f.attrs["kinds"] = json.dumps(KINDS)
            f.attrs["config"] = config.to_json()
            f.attrs["seed"] = seed
            f.attrs["generator"] = GENERATOR
            f.create_dataset("windows", data=windows, track_times=False)
            f.create_dataset("label", data=label, track_times=False)
            f.create_dataset("split", data=meta[:, 0].astype(np.uint8), track_times=False)
            f.create_dataset("episode", data=meta[:, 1].astype(np.int32), track_times=False)
            f.create_dataset("kind", data=meta[:, 2].astype(np.uint8), track_times=False)
        counts = {
            split: {c: int(((meta[:, 0] == s) & (label == i)).sum()) for i, c in enumerate(CLASSES)}
            for s, split in enumerate(("train", "test"))
        }
        write_json(
            out / "manifest.json",
            {
                "format": FORMAT,
                "generator": GENERATOR,
                "file": path.name,
                "sha256": sha256(path),
                "config": json.loads(config.to_json()),
                "perception_sha256": perception_sha256(config),
                "seed": seed,
                "counts": counts,
                "episodes": len(todo),
                "steps": int(sum(int(p["steps"]) for p in parts)),
                "generation_s": time.perf_counter() - t0,
                "versions": versions(),
            },
        )
        return path


def perception_sha256(config: ContactTypesConfig) -> str:
    """The sha256 of the TDNN runtime the robot perceives with under ``config`` (the shipped
    one, verified against its manifest, unless ``config.tdnn_runtime``): a dataset is the
    perception's as much as the scenes', so a re-shipped TDNN makes a stored dataset stale."""
    if config.tdnn_runtime is not None:
        return sha256(Path(config.tdnn_runtime))
    return shipped_runtime_sha256()


def stale_reason(folder: str | Path, config: ContactTypesConfig) -> str | None:
    """Why the dataset stored in ``folder`` is not the one ``config`` would generate now (its
    manifest records another configuration or another perception's TDNN), or None."""
    manifest = json.loads((Path(folder) / "manifest.json").read_text())
    if manifest.get("config") != json.loads(config.to_json()):
        return "it was generated with another configuration"
    stored, now = manifest.get("perception_sha256"), perception_sha256(config)
    if stored is None:
        return "its manifest names no TDNN runtime checksum (made before they were recorded)"
    if stored != now:
        return (f"it was perceived with another TDNN runtime (sha256 {str(stored)[:12]}..., "
                f"now {now[:12]}...)")  # fmt: skip
    return None


@dataclass
class ContactTypes:
    """A loaded dataset (see the module docstring for the arrays)."""

    windows: np.ndarray
    label: np.ndarray
    split: np.ndarray
    episode: np.ndarray
    kind: np.ndarray
    sha256: str

    def part(self, split: str) -> tuple[np.ndarray, np.ndarray]:
        """(windows, labels) of ``split`` ("train" or "test")."""
        mask = self.split == ("train", "test").index(split)
        return self.windows[mask], self.label[mask]


def load(path: str | Path) -> ContactTypes:
    """Read a dataset after checking it against its manifest (ValueError if it does not match,
    is truncated or is of another format)."""
    path = Path(path)
    manifest_file = path.with_name("manifest.json")
    try:
        manifest = json.loads(manifest_file.read_text())
    except FileNotFoundError:
        raise FileNotFoundError(f"{path}: no manifest.json beside it") from None
    digest = sha256(path)
    if digest != manifest.get("sha256"):
        raise ValueError(f"{path} does not match its manifest (sha256 {digest[:12]}...)")
    try:
        with h5py.File(path, "r") as f:
            if f.attrs.get("format") != FORMAT:
                raise ValueError(f"{path} is not a {FORMAT} file")
            if int(f.attrs.get("generator", -1)) != GENERATOR:
                raise ValueError(f"{path} was made by another generator than version {GENERATOR}")
            if json.loads(f.attrs["channels"]) != list(CHANNELS):
                raise ValueError(f"{path} has other channels than this version reads")
            arrays = {k: f[k][()] for k in ("windows", "label", "split", "episode", "kind")}
    except OSError as err:
        raise ValueError(f"{path} is unreadable: {err}") from err
    return ContactTypes(**arrays, sha256=digest)


def main(argv: Sequence[str] | None = None) -> int:
    """``canny-twin generate contact-types``: the dataset into ``--out``."""
    from canny_twin.cli_args import (
        add_backend_arguments,
        add_dataset_arguments,
        backend_from_args,
        make_folder,
        positive_int,
    )

    default = ContactTypesConfig()
    parser = argparse.ArgumentParser(
        prog="canny-twin generate contact-types",
        description="Generate labelled contact events (collision, push, lean, nothing) with the "
        "robot's perception around each (contact_types.h5 + manifest.json).",
    )
    add_dataset_arguments(parser, "data/contact_types")
    parser.add_argument(
        "--episodes",
        type=positive_int,
        default=default.episodes,
        help=f"train episodes per kind (test: half; default {default.episodes})",
    )
    add_backend_arguments(parser)
    args = parser.parse_args(argv)
    if args.episodes < 2:
        parser.error("--episodes must be >= 2")
    backend = backend_from_args(parser, args)
    config = dataclasses.replace(default, episodes=args.episodes)
    start = time.perf_counter()
    path = generate(make_folder(args.out), config, seed=args.seed, backend=backend)
    counts = json.loads((args.out / "manifest.json").read_text())["counts"]
    print(f"wrote {path} in {time.perf_counter() - start:.1f} s: {counts}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
