"""The compiled model agrees with constants.py, the mount design and the Menagerie conventions."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pytest

from canny_twin.robot import constants as C
from canny_twin.robot.floors import FLOORS, tile_tops
from canny_twin.robot.model import (
    ASSETS_DIR,
    TILE_CONTACT_BIT,
    Handles,
    build_model,
    wheel_traction_limit,
)
from canny_twin.robot.mount import design_mount, shell_inertia


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return build_model()


def _id(model, kind, name):
    return mujoco.mj_name2id(model, kind, name)


def test_every_named_element_resolves(model):
    ids = Handles.resolve(model)
    assert len(ids.led_geoms) == C.LED_COUNT
    assert len(ids.mount_dof) == 6


def test_timestep_and_control_rate(model):
    assert model.opt.timestep == C.TIMESTEP
    assert pytest.approx(1.0 / C.CONTROL_HZ) == C.FRAME_SKIP * C.TIMESTEP


def test_masses_match_constants(model):
    body = lambda n: model.body_mass[_id(model, mujoco.mjtObj.mjOBJ_BODY, n)]  # noqa: E731
    assert body(C.SHELL_BODY) == pytest.approx(C.SHELL_MASS)
    assert body(C.BASE_BODY) == pytest.approx(C.BASE_MASS)
    assert body(C.TOWER_BODY) == pytest.approx(C.TOWER_MASS)
    for wheel in C.WHEEL_BODIES:
        assert body(wheel) == pytest.approx(C.WHEEL_MASS)


def test_shell_inertia_and_com_follow_eq_3_27_and_3_28(model):
    shell = _id(model, mujoco.mjtObj.mjOBJ_BODY, C.SHELL_BODY)
    j_xy, j_z = shell_inertia()
    np.testing.assert_allclose(model.body_inertia[shell], [j_xy, j_xy, j_z], rtol=1e-5)
    np.testing.assert_allclose(model.body_ipos[shell], [0, 0, C.SHELL_COM_ABOVE_SENSOR])


def test_mount_joints_carry_the_designed_springs_and_dampers(model):
    design = design_mount()
    for name, k, c in zip(C.MOUNT_JOINTS, design.stiffness(), design.damping(), strict=True):
        joint = _id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        assert model.jnt_stiffness[joint] == pytest.approx(k, rel=1e-5), name
        assert model.dof_damping[model.jnt_dofadr[joint]] == pytest.approx(c, rel=1e-5), name


def test_sensor_and_shell_sit_where_the_public_code_puts_them(model):
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, _id(model, mujoco.mjtObj.mjOBJ_KEY, C.HOME_KEY))
    mujoco.mj_forward(model, data)
    site = _id(model, mujoco.mjtObj.mjOBJ_SITE, C.FT_SITE)
    assert data.site_xpos[site][2] == pytest.approx(C.SENSOR_HEIGHT)
    geom = _id(model, mujoco.mjtObj.mjOBJ_GEOM, C.SHELL_GEOM)
    mesh = model.geom_dataid[geom]
    vert = model.mesh_vert[
        model.mesh_vertadr[mesh] : model.mesh_vertadr[mesh] + model.mesh_vertnum[mesh]
    ]
    world = data.geom_xpos[geom] + vert @ data.geom_xmat[geom].reshape(3, 3).T
    assert world[:, 2].min() == pytest.approx(C.SHELL_BOTTOM, abs=1e-6)
    assert world[:, 2].max() == pytest.approx(C.SHELL_TOP, abs=1e-6)
    radius = np.hypot(world[:, 0], world[:, 1]).max()
    assert radius == pytest.approx(C.SHELL_CIRCUMRADIUS, abs=1e-6)
    front = world[:, 0].max()
    assert front == pytest.approx(C.SHELL_INRADIUS, abs=1e-6)  # a flat face points forward


def test_drive_actuators_push_along_the_wheel_tangents(model):
    for i, (name, angle) in enumerate(zip(C.DRIVE_ACTUATORS, C.WHEEL_ANGLES, strict=True)):
        act = _id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, name)
        (
            np.testing.assert_allclose(
                model.actuator_gear[act][:3], [-np.sin(angle), np.cos(angle), 0.0], atol=1e-6
            ),
            i,
        )


def test_drive_servos_act_at_the_wheel_contacts_with_the_documented_gain(model):
    for name, site in zip(C.DRIVE_ACTUATORS, C.WHEEL_CONTACT_SITES, strict=True):
        act = _id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, name)
        assert model.actuator_trntype[act] == mujoco.mjtTrn.mjTRN_SITE
        assert model.actuator_trnid[act][0] == _id(model, mujoco.mjtObj.mjOBJ_SITE, site)
        assert model.actuator_gainprm[act][0] == pytest.approx(C.DRIVE_KV)  # velocity servo kv


def test_leds_ring_the_shell_at_led_height():
    from canny_twin.robot.twin import CannyTwin

    twin = CannyTwin()
    z = twin.data.geom_xpos[twin.ids.led_geoms, 2]
    np.testing.assert_allclose(z, C.LED_HEIGHT, atol=5e-3)  # at rest on the settled mount


@pytest.mark.parametrize("floor", list(FLOORS))
def test_floor_sets_contact_softness_and_traction(floor):
    model = build_model(floor=floor)
    preset = FLOORS[floor]
    for p in range(model.npair):
        np.testing.assert_allclose(model.pair_solref[p], [preset.timeconst, preset.dampratio])
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_PAIR, p)
        if name.startswith("wheel"):
            assert model.pair_dim[p] == 1  # frictionless wheel contacts
        else:  # the bumper ring scrapes with the floor's friction
            assert model.pair_friction[p][0] == pytest.approx(preset.friction)
    act = _id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, C.DRIVE_ACTUATORS[0])
    assert model.actuator_forcerange[act][1] == pytest.approx(wheel_traction_limit(preset))
    floor_geom = _id(model, mujoco.mjtObj.mjOBJ_GEOM, C.FLOOR_GEOM)
    expected = mujoco.mjtGeom.mjGEOM_HFIELD if preset.heightfield else mujoco.mjtGeom.mjGEOM_PLANE
    assert model.geom_type[floor_geom] == expected
    tiles = [g for g in range(model.ngeom) if (model.geom_contype[g] & TILE_CONTACT_BIT)]
    if preset.tiled:  # frictionless boxes with the floor's softness, felt only by the wheels
        centres, tops = tile_tops(preset)
        assert len(tiles) == len(tops)
        np.testing.assert_allclose(
            model.geom_solref[tiles], np.tile([preset.timeconst, preset.dampratio], (len(tiles), 1))
        )
        assert (model.geom_condim[tiles] == 1).all() and (model.geom_conaffinity[tiles] == 0).all()
        top = model.geom_pos[tiles, 2] + model.geom_size[tiles, 2]
        np.testing.assert_allclose(np.sort(top), np.sort(tops), atol=1e-9)
        assert np.abs(tops).max() <= preset.lippage
        feel = [g for g in range(model.ngeom) if model.geom_conaffinity[g] & TILE_CONTACT_BIT]
        assert sorted(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) for g in feel) == [
            f"wheel_{i}_collision" for i in range(3)
        ]
    else:
        assert not tiles


def test_xml_follows_menagerie_conventions():
    for name in (C.ROBOT_XML, C.SCENE_XML):
        text = (ASSETS_DIR / name).read_text()
        for line in text.splitlines():
            if not line.lstrip().startswith("<"):
                continue  # continuation lines of comments and attributes
            indent = len(line) - len(line.lstrip(" "))
            assert indent % 2 == 0, f"{name}: odd indentation in {line!r}"
        assert "\t" not in text
    root = ET.parse(ASSETS_DIR / C.ROBOT_XML).getroot()
    classes = {d.get("class") for d in root.iter("default")}
    assert {"visual", "collision"} <= classes
    assert root.find("keyframe/key[@name='home']") is not None
    visual = root.find(".//default[@class='visual']/geom")
    collision = root.find(".//default[@class='collision']/geom")
    assert visual.get("group") == "2" and visual.get("contype") == "0"
    assert collision.get("group") == "3"
