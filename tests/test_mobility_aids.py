"""Chapter 2's sensor and people: the Kinect's geometry and noise, the five classes' bodies and
motions, and the labels of the synthesised Mobility Aids dataset."""

from __future__ import annotations

import json
import math
import shutil

import mujoco
import numpy as np
import pytest
from gl_support import needs_gl

from canny_twin.backends import Backend
from canny_twin.data import mobility_aids as D
from canny_twin.robot import camera as K
from canny_twin.robot.model import Box, build_spec
from canny_twin.scenes import mobility_aids as MA
from canny_twin.scenes import rooms

SMALL = K.Intrinsics.kinect(480, 270)  # half size: the same field of view, 4x fewer pixels


# --- the camera -----------------------------------------------------------------------------------
def test_kinect_intrinsics_give_the_colour_cameras_field_of_view():
    intr = K.Intrinsics.kinect()
    assert intr.fx == intr.fy == pytest.approx(532.2, abs=0.1)
    assert math.degrees(2 * math.atan(intr.ox / intr.fx)) == pytest.approx(
        K.COLOR_HFOV_DEG, abs=0.2
    )
    assert intr.fovy_deg == pytest.approx(K.COLOR_VFOV_DEG)
    lo, hi = intr.depth_columns()  # the depth camera's 70.6 deg: ~100 columns each side lack depth
    assert 100 <= lo <= 106 and 854 <= hi <= 860


def test_projection_and_back_projection_are_inverse():
    rng = np.random.default_rng(0)
    pts = np.column_stack([rng.uniform(-2, 2, 50), rng.uniform(-1, 1, 50), rng.uniform(0.5, 8, 50)])
    intr = K.Intrinsics.kinect()
    back = intr.backproject(intr.project(pts), pts[:, 2])
    np.testing.assert_allclose(back, pts, atol=1e-12)


def test_axial_noise_grows_with_range_as_fankhauser_fitted():
    assert K.axial_sigma(1.0) == pytest.approx(1.3e-3)
    assert K.axial_sigma(8.0) == pytest.approx(16.7e-3)
    assert np.all(np.diff(K.axial_sigma(np.linspace(1.0, 8.0, 20))) > 0)


def test_depth_jet_runs_from_dark_blue_to_dark_red_and_no_depth_is_dark_blue():
    jet = K.depth_jet(np.array([[0.0, K.MAX_DEPTH / 2, K.MAX_DEPTH, 20.0]]))
    assert tuple(jet[0, 0]) == (0, 0, 128)  # matplotlib's jet(0)
    assert tuple(jet[0, 2]) == tuple(jet[0, 3]) == (128, 0, 0)  # jet(1), saturated beyond
    assert jet[0, 1, 1] > 200  # mid-range is green-ish
    with pytest.raises(ValueError, match="H x W"):
        K.depth_jet(np.zeros(5))


def _wall_scene(distance: float):
    """Canny at the origin looking along +x at a wall whose face is ``distance`` from the lens."""
    face = K.CAMERA_FORWARD + distance
    spec = build_spec(obstacles=(Box("wall", (face + 0.05, 0.0, 2.0), (0.05, 20.0, 2.0)),))
    K.add_camera(spec, intr=SMALL)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data


def test_camera_is_one_metre_above_the_floor_and_measures_the_walls_distance():
    needs_gl()
    model, data = _wall_scene(4.0)
    pos, rot = K.optical_pose(model, data)
    assert pos[2] == pytest.approx(K.CAMERA_HEIGHT, abs=1e-6)
    np.testing.assert_allclose(rot[:, 2], [1, 0, 0], atol=1e-9)  # optical axis forward
    np.testing.assert_allclose(rot[:, 1], [0, 0, -1], atol=1e-9)  # image down is down
    cam = K.RGBDCamera(model, intr=SMALL)
    frame = cam.render(data, np.random.default_rng(0))
    cy, cx = SMALL.height // 2, SMALL.width // 2
    assert frame.true_depth[cy - 5 : cy + 5, cx - 5 : cx + 5] == pytest.approx(4.0, abs=2e-3)
    # The floor 2 m ahead is seen f * 1 m / 2 m below the image centre: the camera is 1 m up.
    row = int(SMALL.oy + SMALL.fy * K.CAMERA_HEIGHT / 2.0)
    assert frame.true_depth[row, cx] == pytest.approx(2.0, rel=0.02)
    # Measured depth: the wall's noise is the axial model's sigma at 4 m.
    lo, hi = SMALL.depth_columns()
    wall = slice(0, cy - 20), slice(lo, hi)
    err = (frame.depth[wall] - frame.true_depth[wall]).ravel()
    assert err.std() == pytest.approx(K.axial_sigma(4.0), rel=0.1)
    assert np.all(frame.depth[:, : lo - 1] == 0) and np.all(frame.depth[:, hi + 1 :] == 0)
    cam.close()


def test_nothing_beyond_the_depth_range_is_measured():
    needs_gl()
    model, data = _wall_scene(9.0)
    cam = K.RGBDCamera(model, intr=SMALL)
    frame = cam.render(data, None)
    cy, cx = SMALL.height // 2, SMALL.width // 2
    assert frame.true_depth[cy, cx] == pytest.approx(9.0, abs=5e-3)
    assert frame.depth[: cy - 20].max() == 0.0  # the wall at 9 m: no depth (z_max 8 m)
    assert np.all(frame.depth[-5:, cx] > 0)  # the floor close by is measured
    cam.close()


# --- the people ---------------------------------------------------------------------------------
def _one(person: MA.MobilityPerson, state: MA.PersonState | None = None):
    spec = build_spec()
    MA.add_mobility_person(spec, 0, person)
    model = spec.compile()
    data = mujoco.MjData(model)
    people = MA.MobilityPeople(model, [person])
    state = state or MA.PersonState(xy=np.array([2.0, 0.0]))
    people.apply(data, [state])
    mujoco.mj_kinematics(model, data)
    return model, data, people


def _geom_z(model, data, people, part: str) -> np.ndarray:
    ids = [g for g in np.flatnonzero(people.geom_instance == 0)
           if part in (mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or "")]  # fmt: skip
    return data.geom_xpos[ids, 2]


@pytest.mark.parametrize("height", [1.6, 1.9])
def test_a_standing_pedestrian_is_as_tall_as_their_body_height(height):
    body = MA.Body(height=height, hair=None)
    model, data, people = _one(MA.MobilityPerson("pedestrian", body, speed=0.0))
    head = [g for g in np.flatnonzero(people.geom_instance == 0)
            if mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) == "ma0_head"][0]  # fmt: skip
    top = data.geom_xpos[head, 2] + model.geom_size[head, 2]
    assert top == pytest.approx(height, rel=0.03)


def test_a_walking_persons_lower_foot_stays_on_the_floor_through_the_gait_cycle():
    person = MA.MobilityPerson("pedestrian", MA.Body(height=1.75), speed=1.3)
    spec = build_spec()
    MA.add_mobility_person(spec, 0, person)
    model = spec.compile()
    data = mujoco.MjData(model)
    people = MA.MobilityPeople(model, [person])
    feet = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"ma0_foot_{s}") for s in "lr"]
    knee_heights = []
    for phase in np.linspace(0.0, 1.0, 21)[:-1]:
        people.apply(data, [MA.PersonState(np.zeros(2), phase=phase, speed=1.3)])
        mujoco.mj_kinematics(model, data)
        bottoms = data.geom_xpos[feet, 2] - model.geom_size[feet, 2]
        assert bottoms.min() == pytest.approx(0.0, abs=0.01)
        knee_heights.append(bottoms.max())
    assert max(knee_heights) > 0.05  # the swing foot lifts off


def test_consecutive_frames_differ_for_walkers_and_not_for_people_standing():
    rng = np.random.default_rng(1)
    for cls in MA.CLASSES:
        person = MA.random_person(rng, cls)
        st = MA.PersonState(np.zeros(2), speed=person.speed)
        a = MA.segment_poses(person, st)
        st.advance(person, 1.0 / K.FPS)
        b = MA.segment_poses(person, st)
        moved = max(np.linalg.norm(a[k][0] - b[k][0] - (b["pelvis"][0] - a["pelvis"][0]) * 0)
                    for k in a)  # fmt: skip
        assert moved > 0.02, cls
        still = MA.PersonState(np.zeros(2), speed=0.0)
        c = MA.segment_poses(person, still)
        still.advance(person, 1.0)
        d = MA.segment_poses(person, still)
        assert all(np.allclose(c[k][0], d[k][0]) and np.allclose(c[k][1], d[k][1]) for k in c)


def test_wheelchair_wheels_turn_by_distance_over_radius():
    person = MA.MobilityPerson("wheelchair", speed=1.0, wheel_radius=0.3)
    st = MA.PersonState(np.zeros(2), distance=0.0)
    r0 = MA.segment_poses(person, st)["wheel_l"][1]
    st.distance = 0.5
    r1 = MA.segment_poses(person, st)["wheel_l"][1]
    angle = math.acos(np.clip((np.trace(r0.T @ r1) - 1) / 2, -1, 1))
    assert angle == pytest.approx(0.5 / 0.3, abs=1e-6)
    np.testing.assert_allclose(r0[:, 2], r1[:, 2], atol=1e-12)  # about the axle


def test_seated_people_are_lower_and_people_with_aids_are_slower():
    body = MA.Body(height=1.75)
    _, data, people = _one(MA.MobilityPerson("wheelchair", body, speed=0.0))
    model = _one(MA.MobilityPerson("wheelchair", body, speed=0.0))[0]
    head = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "ma0_head")
    assert 1.1 < data.geom_xpos[head, 2] < 1.45
    rng = np.random.default_rng(2)
    speeds = {c: [MA.random_person(rng, c).speed for _ in range(50)] for c in MA.CLASSES}
    for cls, values in speeds.items():
        lo, hi = MA.SPEED_RANGES[cls]
        assert lo <= min(values) and max(values) <= hi
        if cls != "pedestrian":
            assert np.mean(values) < np.mean(speeds["pedestrian"])


def test_every_part_of_a_person_belongs_to_them_and_nothing_else_does():
    rng = np.random.default_rng(3)
    spec = build_spec()
    people = [MA.random_person(rng, c) for c in ("push_wheelchair", "crutches")]
    for k, p in enumerate(people):
        MA.add_mobility_person(spec, k, p)
    model = spec.compile()
    inst = MA.instance_of_geoms(model)
    names = [
        mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or "" for g in range(model.ngeom)
    ]
    for g, name in enumerate(names):
        expected = int(name[2]) if name.startswith("ma") and name[2].isdigit() else -1
        assert inst[g] == expected, name
    assert (inst == 0).sum() > 60  # pusher, occupant and chair are one instance
    # People never touch the physics.
    assert np.all(model.geom_contype[inst >= 0] == 0)
    assert np.all(model.geom_conaffinity[inst >= 0] == 0)


def test_bad_people_are_refused():
    with pytest.raises(ValueError, match="class"):
        MA.MobilityPerson("bicycle")
    with pytest.raises(ValueError, match="height"):
        MA.Body(height=3.0)
    with pytest.raises(ValueError, match="speed"):
        MA.MobilityPerson("pedestrian", speed=float("nan"))


# --- the dataset's labels -------------------------------------------------------------------------
def _plan(people, starts, robot=(1.0, 3.0, 0.0, 0.0, 0.0), frames=1, split="test1", furniture=()):
    room = rooms.Room(-1, "office", 14.0, 6.0, (rooms._walls(14.0, 6.0), *furniture))
    return D.ScenePlan(split, 0, 0, frames, 1, room, tuple(people), tuple(starts), robot,
                       SMALL.width, SMALL.height)  # fmt: skip


def _labels(plan):
    model, people = D.build_scene(plan)
    data = mujoco.MjData(model)
    motion = D._Motion(plan)
    D._set_robot(model, data, *motion.robot)
    people.apply(data, motion.states)
    mujoco.mj_forward(model, data)
    cam = K.RGBDCamera(model, intr=plan.intrinsics)
    frame = cam.render(data, np.random.default_rng(0))
    amodal = mujoco.Renderer(model, plan.height // 2, plan.width // 2)
    try:
        return D.frame_labels(model, data, people, motion.states, cam, frame, amodal,
                              occluded_too=plan.split == "test2")  # fmt: skip
    finally:
        cam.close()
        amodal.close()


def test_a_lone_person_gets_an_exact_box_and_centroid_depth():
    needs_gl()
    body = MA.Body(height=1.8, hair=None)
    person = MA.MobilityPerson("pedestrian", body, speed=0.0)
    # Camera lens at x = 1.29; the person 4 m ahead, side on.
    (lab,) = _labels(_plan([person], [(5.29, 3.0, math.pi / 2, False)]))
    x, y, w, h = lab["bbox"]
    expected_h = SMALL.fy * 1.8 / 4.0  # the body's height projected at 4 m
    assert h == pytest.approx(expected_h, rel=0.05)
    assert lab["occlusion"] < 0.02 and lab["truncation"] == 0.0
    # The visible surface is the near half of the body: its centroid lies just before 4 m.
    assert 3.8 < lab["depth"] < 4.0
    assert lab["centroid_world"][0] == pytest.approx(5.29 - (4.0 - lab["depth"]), abs=1e-3)
    assert lab["heuristic"]["centred"]["correct"] and lab["heuristic"]["printed"]["correct"]
    assert lab["heuristic"]["centred"]["depth"] == pytest.approx(lab["depth"], abs=0.05)


def test_a_person_behind_another_is_occluded_and_far_people_have_no_depth_label():
    needs_gl()
    rng = np.random.default_rng(4)
    near, behind, far = (MA.random_person(rng, "pedestrian") for _ in range(3))
    starts = [(4.29, 3.0, 0.0, False), (6.29, 3.05, 0.0, False), (10.79, 1.5, 0.0, False)]
    labs = {lab["person"]: lab for lab in _labels(_plan([near, behind, far], starts))}
    assert labs[0]["occlusion"] < 0.05
    assert labs[1]["occlusion"] > 0.4  # mostly hidden by the person in front
    assert labs[2]["depth"] is None and labs[2]["bbox_depthjet"] is None  # 9.5 m: beyond 8 m
    assert labs[2]["bbox"] is not None  # ... but visible in colour


def test_test2_labels_people_that_are_fully_hidden():
    needs_gl()
    hidden = MA.MobilityPerson("walking_frame", MA.Body(height=1.55), speed=0.0)
    cabinet = rooms.Furniture("cabinet", (rooms.Part("box", (4.3, 3.0, 1.1), (0.2, 1.0, 1.1)),))
    for split, expect in (("test1", False), ("test2", True)):
        plan = _plan([hidden], [(5.6, 3.0, 0.0, False)], split=split, furniture=(cabinet,))
        labs = _labels(plan)
        assert bool(labs) == expect
        if expect:
            (lab,) = labs
            assert lab["occluded"] and lab["area"] == 0 and lab["occlusion"] == 1.0
            # The box is the amodal extent: the person's height projected at 4.3 m.
            assert lab["bbox"][3] == pytest.approx(SMALL.fy * 1.55 / 4.31, rel=0.08)


def test_cluster_scores_as_printed_reward_distance_from_the_box_centre():
    box = (0.0, 0.0, 100.0, 200.0)
    n = np.array([500.0, 500.0])
    centres = np.array([[50.0, 100.0], [10.0, 20.0]])  # the first at the box centre
    z = np.array([3.0, 3.0])
    assert np.argmax(D.cluster_scores(n, centres, z, box, centred=True)) == 0
    assert np.argmax(D.cluster_scores(n, centres, z, box, centred=False)) == 1
    # Nearer and larger clusters win, all else equal.
    assert (
        np.argmax(D.cluster_scores(n, centres[[0, 0]], np.array([2.0, 5.0]), box, centred=True))
        == 0
    )
    assert np.argmax(D.cluster_scores(np.array([100.0, 900.0]), centres[[0, 0]], z, box,
                                      centred=True)) == 1  # fmt: skip


def test_plans_are_deterministic_and_the_splits_share_no_room():
    a = D.plan_scene("train", 3, 0, 4, 5, 6)
    b = D.plan_scene("train", 3, 0, 4, 5, 6)
    assert a == b
    seeds = {s: {D.plan_scene(s, i, 0, 1, 1, 6).room.seed for i in range(5)} for s in D.SPLITS}
    assert not (seeds["train"] & seeds["test1"]) and not (seeds["train"] & seeds["test2"])
    with pytest.raises(ValueError, match="max_people"):
        D.MobilityAidsConfig(max_people=7)


TINY = D.MobilityAidsConfig(train_frames=2, test1_frames=1, test2_frames=2, test2_sequences=1,
                            frames_per_scene=2, frame_stride=3, max_people=3, width=320,
                            height=180)  # fmt: skip


def test_the_dataset_is_reproducible_verified_and_resumable(tmp_path):
    needs_gl()
    a, b = tmp_path / "a", tmp_path / "b"
    quiet = {"log": lambda *_: None}
    one = Backend(workers=1)
    ma = json.loads(D.generate(a, TINY, seed=3, backend=Backend(workers=2), **quiet).read_text())
    # Same bytes from two spawned workers and from one process; a rerun after losing a
    # finished scene renders only that one and gets the same bytes.
    shutil.rmtree(a / "images" / "train" / "train_00000")
    (a / "manifest.json").unlink()
    ma2 = json.loads(D.generate(a, TINY, seed=3, backend=one, **quiet).read_text())
    mb = json.loads(D.generate(b, TINY, seed=3, backend=one, **quiet).read_text())
    for m in (ma2, mb):
        assert m["annotations"] == ma["annotations"]
        assert m["images_sha256"] == ma["images_sha256"]
    split = D.load(b, "test2")
    images = split.coco["images"]
    assert [im["frame_index"] for im in images] == [0, 1]
    assert {a["track_id"] for a in split.coco["annotations"]} <= {
        f"test2_00000/{k}" for k in range(3)
    }
    assert split.image_path(images[0], "depthjet").is_file()
    # The replay of the sequence: images, boxes, people and poses on the frame timeline.
    from canny_twin.replay.mobility_aids import write_sequence_replay
    from canny_twin.replay.recorder import read_entity_paths

    rrd = write_sequence_replay(b, "test2", "test2_00000", tmp_path / "seq.rrd")
    assert {"camera/rgb", "camera/rgb/labels", "camera/depthjet", "world/people",
            "world/robot"} <= read_entity_paths(rrd)  # fmt: skip
    with pytest.raises(ValueError, match="no sequence"):
        write_sequence_replay(b, "test2", "test2_00009", tmp_path / "x.rrd")
    # A changed annotation file and an incomplete dataset are refused with a clear error.
    path = b / "annotations" / "test1.json"
    path.write_text(path.read_text()[:-10])
    with pytest.raises(ValueError, match="does not match its manifest"):
        D.load(b, "test1")
    (b / "manifest.json").unlink()
    with pytest.raises(FileNotFoundError, match="incomplete"):
        D.load(b, "train")
    with pytest.raises(ValueError, match="split"):
        D.load(a, "val")


@pytest.mark.parametrize("facing", ["front", "rear"])
def test_the_optical_pose_from_odometry_is_the_models(facing):
    spec = build_spec()
    K.add_camera(spec, facing=facing, intr=SMALL)
    model = spec.compile()
    data = mujoco.MjData(model)
    data.qpos[0:2] = (1.5, -2.0)
    yaw = 0.7
    data.qpos[3:7] = (math.cos(yaw / 2), 0, 0, math.sin(yaw / 2))
    mujoco.mj_kinematics(model, data)
    mujoco.mj_camlight(model, data)
    pos, rot = K.optical_pose(model, data)
    pos2, rot2 = K.optical_pose_from_odometry(1.5, -2.0, yaw, facing)
    np.testing.assert_allclose(pos2[:2], pos[:2], atol=1e-9)
    assert pos[2] == pytest.approx(K.CAMERA_HEIGHT, abs=1e-3)  # the base rides 1 mm off zero
    np.testing.assert_allclose(rot2, rot, atol=1e-9)


def test_a_standard_walking_frame_moves_without_jumps():
    person = MA.MobilityPerson("walking_frame", MA.Body(height=1.7), speed=0.5, rollator=False)
    xs = []
    for phase in np.linspace(0.0, 1.0, 201):
        st = MA.PersonState(np.zeros(2), phase=phase % 1.0, speed=person.speed)
        xs.append(MA.segment_poses(person, st)["frame"][0][0])
    steps = np.abs(np.diff(xs))
    assert steps.max() < 0.01  # 5 mm per 1/200 of a cycle at most: no jump at the lift's end
    assert max(xs) - min(xs) > 0.1  # it does travel a quarter stride


def test_generate_takes_split_sizes_and_refuses_a_wrong_one(tmp_path, capsys) -> None:
    with pytest.raises(SystemExit) as exit_:
        D.main(["--out", str(tmp_path / "d"), "--train-frames", "0"])
    assert exit_.value.code == 2
    assert "train_frames must be an int >= 1, got 0" in capsys.readouterr().err
    assert not (tmp_path / "d" / "manifest.json").exists()
