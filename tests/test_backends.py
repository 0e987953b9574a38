"""The shards' backends: a local pool and Ray write the same bytes, a killed Ray worker's shard
is retried to the same dataset, and an interrupted run resumes from its finished shards."""

from __future__ import annotations

import json

import pytest

from canny_twin import cli
from canny_twin.backends import Backend, ensure_ray, run_shards
from canny_twin.data import collision_data as cd
from canny_twin.data import force_data as fd
from canny_twin.studies.scale_out import kill_first_task

SMALL = cd.CollisionConfig(examples=40, n_rooms=6, map_poses=5)
FORCE_SETS = ["vinyl_rest_test", "carpet_motion_test"]


def _square(x: int) -> int:
    return x * x


def test_a_backend_says_what_is_wrong_with_it() -> None:
    with pytest.raises(ValueError, match="backend must be one of"):
        Backend("spark")
    with pytest.raises(ValueError, match=r"Backend.workers must be an integer >= 1"):
        Backend("local", 0)
    with pytest.raises(ValueError, match="use it with backend 'ray'"):
        Backend("local", 2, "auto")


def test_local_shards_come_back_with_their_index() -> None:
    for workers in (1, 2):
        got = dict(run_shards(_square, [1, 2, 3, 4], Backend("local", workers)))
        assert got == {0: 1, 1: 4, 2: 9, 3: 16}


def test_the_cli_refuses_an_address_without_ray(capsys) -> None:
    with pytest.raises(SystemExit) as stop:
        cli.main(["generate", "collision", "--address", "auto", "--out", "/tmp/x-never"])
    assert stop.value.code == 2
    assert "--address: needs --backend ray" in capsys.readouterr().err


# --- Ray (an optional dependency: these skip without it) ---------------------------------------


@pytest.fixture(scope="module")
def ray():
    pytest.importorskip("ray")
    ray = ensure_ray(Backend("ray", 2))  # a local instance of 2 CPUs, as CI's machine has
    yield ray
    ray.shutdown()


def test_ray_runs_the_shards_with_their_index(ray) -> None:
    # a library function: Ray's workers import it by name (a test module is not importable)
    got = dict(run_shards(json.dumps, [[3], {"a": 4}, 5], Backend("ray", 2)))
    assert got == {0: "[3]", 1: '{"a": 4}', 2: "5"}


def test_collision_data_has_the_same_bytes_on_ray_even_with_a_worker_killed(ray, tmp_path) -> None:
    local = cd.generate_dataset(tmp_path / "local", SMALL, seed=3, backend=Backend("local", 2))
    killed: list = []
    hunter = kill_first_task("_room_shard", killed)
    on_ray = cd.generate_dataset(tmp_path / "ray", SMALL, seed=3, backend=Backend("ray", 2))
    hunter.join(timeout=1)
    assert killed, "no Ray worker was seen running a room"
    assert fd.sha256(on_ray) == fd.sha256(local)
    for shard in (tmp_path / "local" / "shards").glob("*.h5"):
        assert fd.sha256(tmp_path / "ray" / "shards" / shard.name) == fd.sha256(shard)


def test_an_interrupted_ray_run_resumes_from_its_finished_rooms(ray, tmp_path) -> None:
    out = tmp_path / "data"
    first = cd.generate_dataset(out, SMALL, seed=4, backend=Backend("ray", 2))
    digest = fd.sha256(first)
    shards = sorted((out / "shards").glob("*.h5"))
    kept = {s: s.stat().st_mtime_ns for s in shards[1:]}
    shards[0].unlink()  # as if the driver stopped before this room finished
    (out / "manifest.json").unlink()
    lines: list[str] = []
    again = cd.generate_dataset(out, SMALL, seed=4, backend=Backend("ray", 2), log=lines.append)
    assert lines[0].startswith("1 rooms to drive")
    assert all(s.stat().st_mtime_ns == t for s, t in kept.items())
    assert fd.sha256(again) == digest


def test_force_sets_have_the_same_bytes_on_ray(ray, tmp_path) -> None:
    def digests(backend):
        out = tmp_path / backend.kind
        got = fd.generate_suite(out, scale=0.01, sets=FORCE_SETS, progress=False, backend=backend)
        return {name: m["sha256"] for name, m in got.items()}

    assert digests(Backend("ray", 2)) == digests(Backend("local", 2))
    manifest = json.loads((tmp_path / "ray" / "vinyl_rest_test.json").read_text())
    assert manifest["sha256"] == fd.sha256(tmp_path / "ray" / "vinyl_rest_test.h5")


def test_the_memory_sweep_gives_the_same_figures_on_any_backend(tmp_path) -> None:
    """Fig. 3.8's networks as shards: two spawned workers give the serial run's e_F, in order."""
    from canny_twin.studies import force_filters as ff

    data = tmp_path / "suite"
    fd.generate_suite(data, scale=0.004, sets=list(ff.SWEEP_SETS), progress=False, workers=1)
    args = ff.Args(memories=(0, 3), sweep_epochs=1, workers=1)
    serial = ff._memory_sweep(args, data)
    parallel = ff._memory_sweep(ff.Args(memories=(0, 3), sweep_epochs=1, workers=2), data)
    assert serial == parallel and len(serial["imu"]) == len(serial["no_imu"]) == 2
    assert serial["imu"] != serial["no_imu"]  # the IMU changes the network's inputs


def test_the_receptive_field_sweep_gives_the_same_figures_on_any_backend(tmp_path) -> None:
    """Fig. 4.6's networks as shards: two spawned workers give the in-process run's APs."""
    import numpy as np

    from canny_twin.learners import collision_fcn as fcn
    from canny_twin.scenes.rooms import split_seeds
    from canny_twin.studies import collision_maps as cm

    config = cd.CollisionConfig(examples=60, n_rooms=6, map_poses=5, splits=("train", "val"))
    data = cd.load_dataset(cd.generate_dataset(tmp_path / "d", config, seed=1, workers=1,
                                               log=lambda line: None))  # fmt: skip
    perm = np.random.default_rng(0).permutation(data.select(split_seeds("train", n_rooms=6)))
    val = split_seeds("val", n_rooms=6)
    cfg = fcn.TrainConfig(epochs=1, batch=16)

    def sweep(backend, models):
        return cm._fig4_6(data, perm, val, cfg, True, tmp_path / models, "t", backend)

    serial = sweep(Backend("local", 1), "m1")
    parallel = sweep(Backend("local", 2), "m2")
    assert serial == parallel and len(serial["known"]) == len(cm.QUICK["fig4_6_sizes"])


def test_twin_participants_as_shards_give_the_serial_results() -> None:
    """The chapter 5 twin study's participants on two workers, each in a scene of its own,
    learn what the serial run with one shared scene learns (push runs do not depend on order)."""
    import numpy as np

    from canny_twin.scenes import hallway, passing
    from canny_twin.scenes import people as people_model
    from canny_twin.studies import interaction as social
    from canny_twin.studies import social_navigation as sn

    population = people_model.study_population()[:2]
    scene = passing.HallwayScene(hallway.layout(), [population[0]])
    serial = [
        social.run_participant(p, seed=k, scene=scene, n_learned=2, max_iterations=5)
        for k, p in enumerate(population)
    ]
    jobs = [(p, population[0], k, 2, 5) for k, p in enumerate(population)]
    sharded = dict(run_shards(sn.twin_participant, jobs, Backend("local", 2)))
    for k, want in enumerate(serial):
        got = sharded[k]
        np.testing.assert_array_equal(got.theta1, want.theta1)
        np.testing.assert_array_equal(got.theta2, want.theta2)
        for a, b in zip(got.cycle2, want.cycle2, strict=True):
            np.testing.assert_array_equal(a.xy, b.xy)


def test_repeats_summarise_each_figure_over_the_seeds() -> None:
    from canny_twin.studies.repeats import summary

    got = summary([{"ap": 0.5, "e": 1.0}, {"ap": 0.7, "e": 1.0}, {"ap": 0.6, "e": 1.0}])
    assert got["ap"]["values"] == [0.5, 0.7, 0.6]
    assert abs(got["ap"]["mean"] - 0.6) < 1e-12 and abs(got["ap"]["std"] - 0.1) < 1e-12
    assert got["e"]["std"] == 0.0


def test_repeats_need_two_seeds(capsys) -> None:
    from canny_twin.studies import repeats

    with pytest.raises(SystemExit):
        repeats.main(["--seeds", "1"])
    assert "at least 2" in capsys.readouterr().err


def test_gathered_shards_reach_the_driver_with_the_same_bytes(ray, tmp_path) -> None:
    """--gather: the workers write in scratch folders of their own and send the files; the
    driver writes them (here the same machine, but no worker touches the output folder)."""
    gather = Backend("ray", 2, gather=True)
    local = cd.generate_dataset(tmp_path / "local", SMALL, seed=5, backend=Backend("local", 2))
    sent = cd.generate_dataset(tmp_path / "sent", SMALL, seed=5, backend=gather)
    assert fd.sha256(sent) == fd.sha256(local)
    got = fd.generate_suite(tmp_path / "fs", scale=0.01, sets=FORCE_SETS, progress=False,
                            backend=gather)  # fmt: skip
    want = fd.generate_suite(tmp_path / "fl", scale=0.01, sets=FORCE_SETS, progress=False,
                             backend=Backend("local", 1))  # fmt: skip
    assert {k: m["sha256"] for k, m in got.items()} == {k: m["sha256"] for k, m in want.items()}
    assert not list((tmp_path / "fs").glob("*.tmp*"))
    fd.load(tmp_path / "fs" / "vinyl_rest_test.h5")  # its manifest verifies


def test_gather_needs_ray() -> None:
    with pytest.raises(ValueError, match="gather sends Ray workers' files"):
        Backend("local", 2, gather=True)


def test_the_local_backend_never_imports_ray() -> None:
    """Ray is optional: the generators, studies and the main job's modules run without it."""
    import subprocess
    import sys

    code = (
        "import sys, json\n"
        "import canny_twin.reproduce, canny_twin.data.collision_data, canny_twin.data.force_data\n"
        "import canny_twin.studies.social_navigation, canny_twin.studies.collision_maps\n"
        "from canny_twin.backends import Backend, run_shards\n"
        "assert dict(run_shards(json.dumps, [1, 2], Backend('local', 2))) == {0: '1', 1: '2'}\n"
        "print('ray' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False", out.stderr


def test_table_4_1_networks_as_shards_train_what_one_process_trains(tmp_path) -> None:
    """collision_full's dilated FCN and LeNet as two spawned shards on one thread each give the
    weights one process gives on one thread."""
    import torch

    from canny_twin.learners import collision_fcn as fcn
    from canny_twin.studies import collision_maps as cm

    config = cd.CollisionConfig(examples=40, n_rooms=6, map_poses=5, splits=("train",))
    data = cd.load_dataset(cd.generate_dataset(tmp_path / "d", config, seed=2, workers=1,
                                               log=lambda line: None))  # fmt: skip
    index = data.select(sorted(set(data.examples["room"].tolist())))
    cfg = fcn.TrainConfig(epochs=1, batch=16)
    jobs = [(arch, data, index, cfg, None, 1) for arch in ("dilated_fcn", "lenet")]
    serial = dict(run_shards(cm.train_network, jobs, Backend("local", 1)))
    parallel = dict(run_shards(cm.train_network, jobs, Backend("local", 2), fresh=True))
    for i in (0, 1):
        for (k, a), b in zip(serial[i][0].state_dict().items(),
                             parallel[i][0].state_dict().values(), strict=True):  # fmt: skip
            assert torch.equal(a, b), k
