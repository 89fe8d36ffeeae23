"""The shipped walking scenarios run long enough to walk, turn, step up or be pushed — on the in-process harness
(the very nodes and bus models of ``johnnie-bench run``, built from the scenario as the processes are), each only
as long as the behaviour takes; judged from the plant's ground truth, never the host's estimate. The whole
acceptance walks (20 steps and more) are in benchmarks/walk_acceptance.py."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bench.runner import scenario
from bench.runner.in_process import InProcessBench
from canbus.protocol import HostState
from tests.in_process_scenario import in_process_bench

LOADED_N = 50.0  # a foot carries weight (standing: ~200 N each)


def _yaw(q) -> float:
    return math.atan2(2 * (q[0] * q[3] + q[1] * q[2]), 1 - 2 * (q[2] ** 2 + q[3] ** 2))


class Walk:
    """A scenario stepped on the in-process harness with the ground truth sampled every host cycle."""

    def __init__(self, name: str) -> None:
        self.scenario = scenario.load(name)
        self.bench: InProcessBench = in_process_bench(self.scenario)
        self.controller = self.bench.host.controller
        self.min_height = self.scenario.passing.get("min_base_height", 0.6)
        self.samples: list = []  # (t, com, base position, yaw, {side: in contact}, {side: sole position})
        self.start = self.bench.plant.ground_truth()

    def run_until(self, t_s: float) -> None:
        plant = self.bench.plant
        while plant.t_ns * 1e-9 < t_s:
            self.bench.tick()
            if plant.tick % 5:
                continue
            gt = plant.ground_truth()
            assert gt.base_position[2] > self.min_height, f"{self.scenario.name}: fell at {gt.t_ns * 1e-9:.2f} s"
            soles = {s: plant.data.site_xpos[plant.contacts.sole_site[s]].copy() for s in ("l", "r")}
            contact = {s: gt.feet[s].force[2] > LOADED_N for s in ("l", "r")}
            yaw = _yaw(gt.base_quaternion)
            self.samples.append((gt.t_ns * 1e-9, gt.com.copy(), gt.base_position.copy(), yaw, contact, soles))
        assert self.bench.host.state is HostState.WALKING, self.bench.host.events[-3:]

    def landing_s(self, step: int) -> float:
        """When the swing foot of single support ``step`` (0: the first) lands, on the run's clock."""
        gait = self.controller.gait
        return (
            self.controller.gait_start_ns * 1e-9
            + self.controller.reference.single_support_start(step)
            + (gait.single_support_time)
        )

    def reference_advance(self, t_s: float) -> float:
        ref = self.controller.reference
        t = t_s - self.controller.gait_start_ns * 1e-9
        return float(ref.sample(t).cog_position[0] - ref.sample(0.0).cog_position[0])

    def swung(self, side: str) -> bool:
        """The foot left the ground and is back on it."""
        states = [s[4][side] for s in self.samples]
        lifted = states.index(False) if False in states else None
        return lifted is not None and True in states[lifted:]

    def start_walking(self) -> None:
        """Until the controller has started (the boards are enabled at ~0.22 s)."""
        self.run_until(0.3)
        assert self.controller.gait_start_ns > 0


def takes_its_first_step(name: str) -> None:
    """A straight walk through its first landing: the swing foot left the ground and came back, the COM advanced
    with the reference (at least 60 % of its advance, which is at least a quarter step)."""
    w = Walk(name)
    w.start_walking()
    end = w.landing_s(0) + 0.1
    w.run_until(end)
    first = w.controller.reference.plan.footsteps[2].side[0]  # target of single support 0: "left" / "right"
    assert w.swung(first)
    advance = float(w.samples[-1][1][0] - w.start.com[0])
    reference = w.reference_advance(end)
    assert reference > 0.25 * w.scenario.gait["step_length"], reference
    assert advance > 0.6 * reference, (advance, reference)


def test_walk_takes_its_first_step():
    """walk: 2.4 km/h, 0.55 m steps (the other straight walks: test_shipped_straight_walks.py)."""
    takes_its_first_step("walk")


def test_curve_turns_with_its_first_step():
    """curve (+π/16 per step, the right foot first): by the first landing the pelvis has turned left by at least
    a quarter of a step's heading change, and the right foot swung."""
    w = Walk("curve")
    w.start_walking()
    w.run_until(w.landing_s(0) + 0.1)
    turn = w.samples[-1][3] - w.samples[0][3]
    assert turn > 0.25 * w.scenario.gait["turn_per_step"], turn
    assert w.swung("r")


def test_uneven_steps_up_onto_the_first_box():
    """uneven: landing 2 (0.8 m) is on the 2 cm box that starts at x = 0.6 m: that sole carries weight 2 cm
    higher than it stood on the floor."""
    w = Walk("uneven")
    w.start_walking()
    floor = w.samples[-1][5]["r"][2]
    w.run_until(w.landing_s(1) + 0.15)
    *_, contact, soles = w.samples[-1]
    on_box = [s for s in ("l", "r") if contact[s] and soles[s][0] > 0.6]
    assert on_box, (contact, soles)
    assert soles[on_box[0]][2] - floor == pytest.approx(0.02, abs=0.004)


def test_push_is_survived_mid_walk():
    """push: the 40 N forward push for 0.2 s at 5 s (8 N·s) reaches the robot — its COM speeds up by roughly
    8 N·s / 40 kg within the push — and it walks on for 0.2 s after it without falling."""
    w = Walk("push")
    push = w.scenario.pushes[0]
    w.run_until(push.start_s)
    before = w.bench.plant.ground_truth().com_velocity[0]
    w.run_until(push.start_s + push.duration_s)
    after = w.bench.plant.ground_truth().com_velocity[0]
    mass = float(np.sum(w.bench.plant.model.body_mass))
    expected = push.force[0] * push.duration_s / mass
    assert after - before == pytest.approx(expected, rel=0.5), (after - before, expected)
    w.run_until(push.start_s + push.duration_s + 0.2)


def test_push_walk_survives_a_lateral_push_at_2_4_kmh():
    """push_walk (2.4 km/h, step adjustment on): 5 N·s to the left early in a right single support rolls the robot
    onto its swinging left foot. The host raises the swing foot by the roll it measures, and the ankles hold the
    capture-point error it measures (the share of it a landing answers is within their capacity), so that landing
    stays where the plan has it: the sole lands within 4 cm of it (ground truth; with the fixed plan it touches
    down early, 5.6 cm short), and the robot walks on for 2.7 s after the push, past the point where the fixed
    plan falls (6.5 s; README "Push recovery")."""
    w = Walk("push_walk")
    push = w.scenario.pushes[0]
    w.run_until(push.start_s + push.duration_s)
    c = w.controller
    i = c.reference.single_support_at(push.start_s - c.gait_start_ns * 1e-9)
    assert i is not None and c.reference.plan.footsteps[i + 1].side == "right"
    w.run_until(w.landing_s(i) + 0.15)
    landing = c.reference.plan.footsteps[i + 2].position
    assert landing.tobytes() == c.nominal_plan.footsteps[i + 2].position.tobytes()
    assert abs(w.samples[-1][5]["l"][0] - landing[0]) < 0.04, (w.samples[-1][5]["l"], landing)
    w.run_until(push.start_s + push.duration_s + 2.7)
