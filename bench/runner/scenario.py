"""Scenarios: TOML files that say what a bench run does (clock, duration, seed, controller, gait, plant, pushes,
faults, pass criteria). Shipped ones live in ``bench/runner/scenarios/``; users pass their own path.

A file is validated against :data:`SCHEMA` (jsonschema) on load; a bad file raises :class:`ScenarioError` with
the file, the key and the allowed range or values, e.g. ``walk.toml: gait.speed: 7.0 is greater than the
maximum of 2.0``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from bench.runner.faults import FAULT_ARRAY, FaultSpec
from bench.runner.faults import parse as parse_faults
from bench.toml_config import ConfigError, load_toml
from bench.toml_config import integer as _integer
from bench.toml_config import number as _number

SCENARIO_DIR = Path(str(resources.files("bench.runner") / "scenarios"))


class ScenarioError(ConfigError):
    """A scenario file that cannot be used; the message names the file, the key and why."""


_VEC3 = {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3}

SCHEMA = {
    "type": "object",
    "additionalProperties": False,
    "required": ["name", "duration"],
    "properties": {
        "name": {"type": "string", "minLength": 1},
        "description": {"type": "string"},
        "duration": _number(0.01, 3600, "simulated time [s]"),
        "seed": _integer(0, 2**32 - 1, "noise seed"),
        "clock": {"enum": ["lockstep", "realtime"]},
        "host": {
            "type": "object",
            "additionalProperties": False,
            "properties": {
                "controller": {"enum": ["hold", "impedance", "computed-torque"]},
                "modeled_compute_ms": _number(0, 100, "computation time of the host per cycle [ms]"),
                "stale_cycles_limit": _integer(1, 1000, "cycles a frame may be missing before the safe stop"),
            },
        },
        "gait": {
            "type": "object",
            "additionalProperties": False,
            "properties": {
                "speed": _number(0.0, 2.0, "walking speed [m/s]"),
                "step_length": _number(0.05, 1.0, "step length [m]"),
                "step_time": _number(0.2, 3.0, "time per step [s]"),
                "double_support_share": _number(0.05, 0.8, "share of a step in double support"),
                "step_width": _number(0.08, 0.4, "lateral distance of the feet [m]"),
                "foot_lift": _number(0.0, 0.2, "swing foot height [m]"),
                "lateral_zmp": {"enum": ["middle", "inner_edge"]},
                "n_steps": _integer(0, 1000, "number of steps"),
                "turn_per_step": _number(-0.6, 0.6, "heading change per step [rad]"),
                "ground_heights": {"type": "array", "items": _number(-0.2, 0.2, "ground height per step [m]")},
                "z_cog": _number(0.5, 1.1, "COG height [m]"),
                "zmp_margin": _number(0.0, 0.1, "frontal ZMP travel kept inside the foot edges [m]"),
                "start_time": _number(0.2, 10.0, "double-support shift from standing [s]"),
                "stop_time": _number(0.2, 10.0, "double-support shift back to standing [s]"),
                "first_swing": {"enum": ["left", "right"]},
                "arm_swing": _number(-1.0, 1.0, "shoulder-pitch amplitude [rad]"),
                "pelvis_yaw_amplitude": _number(-0.5, 0.5, "pelvis joint amplitude [rad]"),
                "step_adjustment": {
                    "type": "boolean",
                    "description": "re-plan the next landing from the measured capture point (impedance control)",
                },
                "multibody_zmp": {
                    "type": "boolean",
                    "description": "COG reference corrected for the legs' dynamics (impedance control, fixed plan)",
                },
                "hold_swing": {
                    "type": "boolean",
                    "description": "swing leg turned against the stance leg's measured deviation (impedance control)",
                },
                "heading_hold": {
                    "type": "boolean",
                    "description": "footsteps turned against the heading lost to the feet turning on the ground "
                    "(impedance control, with step_adjustment)",
                },
            },
        },
        "plant": {
            "type": "object",
            "additionalProperties": False,
            "properties": {
                "ideal_sensors": {"type": "boolean", "description": "no noise, no gyro bias"},
                "gear_friction": {"type": "boolean", "description": "the model's gear friction on (default true)"},
                "knee": _number(0.0, 1.2, "knee angle of the standing start [rad]"),
                "perturb": {
                    "type": "object",
                    "description": "the plant's masses, COMs, inertias, gear friction and sole stiffness off the "
                    "host's nominal model (bench.plant.perturbation)",
                    "additionalProperties": False,
                    "required": ["share"],
                    "properties": {
                        "share": _number(0.0, 0.5, "largest relative change of each parameter"),
                        "seed": _integer(0, 2**32 - 1, "seed of the draws (default: the scenario's seed)"),
                    },
                },
                "terrain": {
                    "type": "array",
                    "description": "boxes on the floor (bench.plant.terrain.TerrainBox)",
                    "items": {
                        "type": "object",
                        "additionalProperties": False,
                        "required": ["x_min", "x_max", "height"],
                        "properties": {
                            "x_min": _number(-100, 100, "box start along x [m]"),
                            "x_max": _number(-100, 100, "box end along x [m]"),
                            "y_min": _number(-100, 100, "box start along y [m]"),
                            "y_max": _number(-100, 100, "box end along y [m]"),
                            "height": _number(0.001, 0.5, "box top above the floor [m]"),
                        },
                    },
                },
            },
        },
        "push": {
            "type": "array",
            "items": {
                "type": "object",
                "additionalProperties": False,
                "required": ["start", "duration", "force"],
                "properties": {
                    "body": {"type": "string"},
                    "start": _number(0, 3600, "when [s]"),
                    "duration": _number(0.0002, 10, "how long [s]"),
                    "force": _VEC3,
                },
            },
        },
        "fault": FAULT_ARRAY,
        "pass": {
            "type": "object",
            "additionalProperties": False,
            "properties": {
                "min_distance": _number(-100, 1000, "distance walked along x at least [m]"),
                "max_lateral_drift": _number(0, 100, "largest |y| of the base [m]"),
                "speed_tolerance": _number(0, 1, "relative error of the steady mean speed"),
                "min_base_height": _number(0, 2, "the robot fell if the base goes lower [m]"),
                "min_turn": _number(-10, 10, "heading change of the pelvis at least [rad]"),
                "max_deadline_misses": _integer(0, 10**9, "host cycles allowed to miss"),
            },
        },
    },
}


@dataclass(frozen=True)
class PushSpec:
    start_s: float
    duration_s: float
    force: tuple[float, float, float]
    body: str = "torso"


@dataclass(frozen=True)
class Scenario:
    """A validated scenario. ``source`` is the file it came from, ``text`` its content (attached to the log)."""

    name: str
    duration_s: float
    source: Path
    text: str
    description: str = ""
    seed: int = 0
    clock: str = "lockstep"
    host: dict = field(default_factory=dict)
    gait: dict = field(default_factory=dict)
    plant: dict = field(default_factory=dict)
    pushes: tuple[PushSpec, ...] = ()
    passing: dict = field(default_factory=dict)
    faults: tuple[FaultSpec, ...] = ()  # the [[fault]] entries (bench.runner.faults)

    @property
    def controller(self) -> str:
        return self.host.get("controller", "impedance" if self.gait else "hold")


def shipped() -> list[str]:
    """Names of the scenarios shipped with the bench."""
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))


def resolve(name_or_path: str) -> Path:
    """A shipped scenario by name (``walk``) or a user's file by path."""
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        return path
    candidate = SCENARIO_DIR / f"{name_or_path}.toml"
    if candidate.exists():
        return candidate
    raise ScenarioError(f"no scenario {name_or_path!r}: not a file, and not one of {', '.join(shipped())}")


def load(name_or_path: str) -> Scenario:
    path = resolve(name_or_path)
    try:
        raw, text = load_toml(path, SCHEMA)
    except ConfigError as exc:
        raise ScenarioError(str(exc)) from None
    pushes = tuple(
        PushSpec(p["start"], p["duration"], tuple(p["force"]), p.get("body", "torso")) for p in raw.get("push", [])
    )
    gait, controller = raw.get("gait", {}), raw.get("host", {}).get("controller", "impedance")
    for option in ("step_adjustment", "multibody_zmp", "hold_swing", "heading_hold"):
        if gait.get(option) and controller != "impedance":
            raise ScenarioError(
                f'{path.name}: gait.{option}: true needs host.controller = "impedance" (not {controller!r})'
            )
    if gait.get("multibody_zmp") and gait.get("step_adjustment"):
        raise ScenarioError(f"{path.name}: gait.multibody_zmp needs a fixed footstep plan: not with step_adjustment")
    if gait.get("heading_hold") and not gait.get("step_adjustment"):
        raise ScenarioError(f"{path.name}: gait.heading_hold: true needs gait.step_adjustment = true")
    try:
        faults = parse_faults(raw.get("fault", []), path)
    except ConfigError as exc:
        raise ScenarioError(str(exc)) from None
    return Scenario(
        name=raw["name"],
        duration_s=raw["duration"],
        source=path,
        text=text,
        description=raw.get("description", ""),
        seed=raw.get("seed", 0),
        clock=raw.get("clock", "lockstep"),
        host=raw.get("host", {}),
        gait=raw.get("gait", {}),
        plant=raw.get("plant", {}),
        pushes=pushes,
        passing=raw.get("pass", {}),
        faults=faults,
    )
