"""The perturbed plant (bench/plant/perturbation.py): every parameter class moves, within its
share, the same seed gives the same plant and another seed another one; the host's model stays nominal."""

from __future__ import annotations

import numpy as np
import pytest

from bench.plant.perturbation import SOLE_JOINTS, ModelPerturbation
from bench.plant.plant import Plant, PlantConfig
from host_controller.robot_model import RobotModel


def parameters(plant: Plant) -> dict[str, np.ndarray]:
    m = plant.model
    soles = [m.jnt_stiffness[m.joint(n).id] for n in SOLE_JOINTS]
    return {
        "mass": m.body_mass[1:].copy(),
        "inertia": m.body_inertia[1:].copy(),
        "com": m.body_ipos[1:].copy(),
        "coulomb": m.dof_frictionloss[plant.dof_index].copy(),
        "viscous": m.dof_damping[plant.dof_index].copy(),
        "sole": np.array(soles),
    }


def test_every_parameter_moves_within_its_share_and_the_seed_decides():
    nominal = parameters(Plant(PlantConfig()))
    a = parameters(Plant(PlantConfig(perturbation=ModelPerturbation(0.1, seed=3))))
    again = parameters(Plant(PlantConfig(perturbation=ModelPerturbation(0.1, seed=3))))
    other = parameters(Plant(PlantConfig(perturbation=ModelPerturbation(0.1, seed=4))))
    for key in ("mass", "inertia", "coulomb", "viscous", "sole"):
        moved = nominal[key] > 0
        ratio = a[key][moved] / nominal[key][moved]
        assert np.all(np.abs(ratio - 1.0) <= 0.1 + 1e-12), key
        assert np.std(ratio) > 0.02, key  # each its own factor
    shift = np.linalg.norm(a["com"] - nominal["com"], axis=1)
    reach = np.linalg.norm(nominal["com"], axis=1) + 0.01
    assert np.all(shift <= 0.1 * reach + 1e-12) and shift.max() > 0.0
    for key in a:
        np.testing.assert_array_equal(a[key], again[key])
        assert not np.array_equal(a[key], other[key]), key


def test_the_host_keeps_the_nominal_model():
    plant = Plant(PlantConfig(perturbation=ModelPerturbation(0.1, seed=3)))
    host = RobotModel()
    assert plant.perturbed["mass_kg"] != pytest.approx(plant.perturbed["mass_nominal_kg"], abs=1e-3)
    assert float(host.model.body_mass.sum()) == pytest.approx(plant.perturbed["mass_nominal_kg"])


def test_a_share_outside_the_range_is_refused():
    with pytest.raises(ValueError, match="outside"):
        ModelPerturbation(1.5)


def test_the_ground_truth_centre_of_mass_is_the_mass_weighted_mean_of_the_perturbed_bodies():
    """MuJoCo divides a subtree's Σ m·x by the subtree mass it computed when the model was compiled: after the
    masses change it must be computed again (mj_setConst), or the plant's COM, the walks' distance and speed
    scale with the new total mass (3.5 % for seed 1)."""
    plant = Plant(PlantConfig(perturbation=ModelPerturbation(0.1, seed=1)))
    plant.reset_standing(0.98)
    m, d = plant.model, plant.data
    bodies = np.arange(1, m.nbody)
    mass = m.body_mass[bodies]
    expected = (mass[:, None] * d.xipos[bodies]).sum(axis=0) / mass.sum()
    np.testing.assert_allclose(plant.ground_truth().com, expected, rtol=0, atol=1e-9)
