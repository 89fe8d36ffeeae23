"""Footstep planner: where and with which yaw each foot lands (straight, curves, uneven ground)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from host_controller.gait_parameters import GaitParameters, Side


@dataclass(frozen=True)
class Footstep:
    """A foot placement: side, sole-centre position (x, y, z) in world [m], yaw about z [rad]."""

    side: Side
    position: np.ndarray
    yaw: float

    def lateral_axis(self) -> np.ndarray:
        return np.array([-math.sin(self.yaw), math.cos(self.yaw)])

    def heading_axis(self) -> np.ndarray:
        return np.array([math.cos(self.yaw), math.sin(self.yaw)])


@dataclass
class FootstepPlan:
    """footsteps[0]: the first swing foot standing, [1]: the first support foot standing, [2 …]: landings
    1 … n_steps + 1 in order (alternating sides; the last one closes the feet side by side)."""

    footsteps: list[Footstep]

    def __len__(self) -> int:
        return len(self.footsteps)

    def record(self) -> dict:
        """The plan for the log (``/host/footsteps``): every footstep's side, sole-centre position [m] and yaw
        [rad], in the host's world frame."""
        return {
            "footsteps": [
                {"side": s.side, "position": [float(v) for v in s.position], "yaw": float(s.yaw)}
                for s in self.footsteps
            ]
        }

    def shifted(self, first: int, offset_xy: Sequence[float]) -> FootstepPlan:
        """A copy with footsteps[first:] moved by offset_xy [m] in world x, y."""
        d = np.array([offset_xy[0], offset_xy[1], 0.0])
        steps = [s if i < first else replace(s, position=s.position + d) for i, s in enumerate(self.footsteps)]
        return FootstepPlan(steps)

    def turned(self, first: int, pivot_xy: Sequence[float], angle: float) -> FootstepPlan:
        """A copy with footsteps[first:] turned by ``angle`` [rad] about the vertical through pivot_xy [m]:
        positions about the pivot, yaws by the angle."""
        c, s = math.cos(angle), math.sin(angle)
        turn = np.array([[c, -s], [s, c]])
        pivot = np.asarray(pivot_xy, dtype=float)[:2]

        def turned_step(step: Footstep) -> Footstep:
            xy = pivot + turn @ (step.position[:2] - pivot)
            return replace(step, position=np.array([xy[0], xy[1], step.position[2]]), yaw=step.yaw + angle)

        return FootstepPlan([step if i < first else turned_step(step) for i, step in enumerate(self.footsteps)])


def _other(side: Side) -> Side:
    return "right" if side == "left" else "left"


def plan_footsteps(
    gait: GaitParameters,
    start_xy: Sequence[float] = (0.0, 0.0),
    start_yaw: float = 0.0,
    turns: Sequence[float] | None = None,
) -> FootstepPlan:
    """Footsteps along a walking line that starts at start_xy with heading start_yaw.

    turns: yaw change per regular step [rad] (default gait.turn_per_step for each): the walking line
    advances step_length along the mean heading of the step (a chord of the curve), each foot sits at
    ±step_width/2 across it, so inner steps come out shorter than outer ones. Heights from
    gait.ground_heights.
    """
    n = gait.n_steps
    turns = [gait.turn_per_step] * n if turns is None else list(turns)
    if len(turns) != n:
        raise ValueError("one turn per regular step")
    half_w = 0.5 * gait.step_width
    point = np.asarray(start_xy, dtype=float)
    yaw = start_yaw
    swing = gait.first_swing

    def foot(side: Side, at: np.ndarray, heading: float, z: float) -> Footstep:
        s = 1.0 if side == "left" else -1.0
        lateral = np.array([-math.sin(heading), math.cos(heading)])
        xy = at + s * half_w * lateral
        return Footstep(side, np.array([xy[0], xy[1], z]), heading)

    steps = [foot(swing, point, yaw, 0.0), foot(_other(swing), point, yaw, 0.0)]
    side = swing
    for i in range(n):
        mid = yaw + 0.5 * turns[i]
        point = point + gait.step_length * np.array([math.cos(mid), math.sin(mid)])
        yaw += turns[i]
        steps.append(foot(side, point, yaw, gait.ground_height(i + 1)))
        side = _other(side)
    steps.append(foot(side, point, yaw, gait.ground_height(n + 1)))
    return FootstepPlan(steps)
