"""johnnie.xml against the joint table (dbc/joints.toml), the anthropometric table and the drive table."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from bench.plant.anthropometry import HEIGHT_M, MASS_KG, segments
from bench.plant.drive import DRIVES
from bench.plant.plant import MODEL_PATH, STEP_NS
from dbc import joint_drives
from firmware_emulator.wiring import JOINT_NAMES

# the joint table of dbc/joints.toml: q_min, q_max [deg]
LIMITS_DEG = {name: (d.q_min_deg, d.q_max_deg) for name, d in joint_drives().items()}
AXES = {"yaw": (0, 0, 1), "roll": (1, 0, 0), "pitch": (0, 1, 0), "knee": (0, 1, 0)}


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(MODEL_PATH))


def test_joints_and_actuators_follow_the_conventions(model: mujoco.MjModel) -> None:
    assert [model.actuator(i).name for i in range(model.nu)] == list(JOINT_NAMES)
    for name in JOINT_NAMES:
        act, joint = model.actuator(name), model.joint(name)
        assert act.trnid[0] == joint.id
        drive = DRIVES[name]
        assert act.gear[0] == drive.ratio
        assert act.ctrlrange == pytest.approx([-drive.tau_max / drive.ratio, drive.tau_max / drive.ratio])
        assert model.dof_armature[joint.dofadr[0]] == pytest.approx(drive.armature, rel=1e-9)
        assert model.dof_frictionloss[joint.dofadr[0]] == pytest.approx(drive.coulomb)
        assert model.dof_damping[joint.dofadr[0]] == pytest.approx(drive.viscous)
        key = name if name in LIMITS_DEG else name.rsplit("_", 1)[0]
        assert np.degrees(joint.range) == pytest.approx(LIMITS_DEG[key])
        kind = "knee" if name.startswith("knee") else name.split("_")[1]
        assert tuple(joint.axis) == AXES[kind]
    assert model.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE
    assert model.body(model.jnt_bodyid[0]).name == "pelvis"


def test_settings(model: mujoco.MjModel) -> None:
    assert round(model.opt.timestep * 1e9) == STEP_NS == 200_000
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert model.opt.solver == mujoco.mjtSolver.mjSOL_NEWTON
    assert model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC


def test_total_mass_and_height(model: mujoco.MjModel) -> None:
    assert model.body_subtreemass[model.body("pelvis").id] == pytest.approx(MASS_KG, abs=0.01)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)  # all joints zero: standing straight, arms hanging
    top = max(
        data.geom_xpos[g][2] + model.geom_rbound[g]
        for g in range(model.ngeom)
        if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE
    )
    sole = data.geom_xpos[model.geom("sole_l").id][2] - model.geom_size[model.geom("sole_l").id][2]
    assert sole == pytest.approx(0.0, abs=1e-9)
    assert top - sole == pytest.approx(HEIGHT_M, abs=0.005)


def test_bodies_carry_the_anthropometric_table(model: mujoco.MjModel) -> None:
    for name, seg in segments().items():
        for side in ("l", "r") if name.endswith("_l") else ("",):
            body = model.body(name[:-1] + side if side else name)
            assert body.mass[0] == pytest.approx(seg.mass, rel=1e-6), body.name
            assert body.ipos == pytest.approx(seg.com, abs=1e-6), body.name
            if seg.transverse_inertia is not None:
                assert body.inertia[:2] == pytest.approx([seg.transverse_inertia] * 2, rel=1e-5), body.name


def test_feet_are_the_documented_plates(model: mujoco.MjModel) -> None:
    for s in "lr":
        g = model.geom(f"sole_{s}")
        assert 2 * g.size[:2] == pytest.approx([0.24, 0.12])
        assert g.friction[:2] == pytest.approx([0.8, 0.02])
        assert g.condim[0] == 4
    colliding = {model.geom(i).name for i in range(model.ngeom) if model.geom_contype[i] or model.geom_conaffinity[i]}
    assert colliding == {"floor", "sole_l", "sole_r"}
