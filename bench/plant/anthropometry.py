"""Segment masses, centre-of-mass positions and lengths of the Johnnie model (1.8 m, 40 kg).

Source: D. A. Winter, "Biomechanics and Motor Control of Human Movement", 4th ed., Wiley 2009, Table 4.1
(segment mass / total body mass, centre of mass / segment length, radius of gyration / segment length, after
Dempster) and Fig. 4.1 (segment lengths as fractions of body height H, after Drillis & Contini 1966).
The paper gives only height and total mass (section I); everything else here is the human proportion scaled to
H = 1.8 m and M = 40 kg, with the robot-like adjustments listed in ``ROBOT_ADJUSTMENTS``. ``johnnie.xml``
carries these numbers; ``tests/plant/test_model.py`` checks that the two agree.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

HEIGHT_M = 1.8
MASS_KG = 40.0

# Winter Table 4.1: segment mass fraction of total body mass.
MASS_FRACTION = {
    "thigh": 0.100,
    "leg": 0.0465,  # shank
    "foot": 0.0145,
    "total_arm": 0.050,
    "head_neck": 0.081,
    "thorax": 0.216,
    "abdomen": 0.139,
    "pelvis": 0.142,
}

# Winter Table 4.1: centre of mass from the proximal end / segment length.
COM_FRACTION_PROXIMAL = {
    "thigh": 0.433,  # greater trochanter / femoral condyles
    "leg": 0.433,  # femoral condyles / medial malleolus
    "total_arm": 0.530,  # glenohumeral joint / ulnar styloid
    "thorax_abdomen": 0.63,  # C7-T1 / L4-L5
    "pelvis": 0.105,  # L4-L5 / greater trochanter
}

# Winter Table 4.1: radius of gyration about the centre of mass / segment length.
GYRATION_FRACTION = {"thigh": 0.323, "leg": 0.302, "total_arm": 0.368}

# Winter Fig. 4.1 (Drillis & Contini): heights and lengths / body height H.
LENGTH_FRACTION = {
    "hip_height": 0.530,  # greater trochanter
    "knee_height": 0.285,
    "ankle_height": 0.039,
    "shoulder_height": 0.818,  # glenohumeral joint, taken also as C7-T1
    "eye_height": 0.936,  # taken as the ear canal (head-and-neck centre of mass)
    "upper_arm": 0.186,
    "forearm": 0.146,
    "hip_width": 0.191,
    "shoulder_width": 0.259,
}

ROBOT_ADJUSTMENTS = {
    "hip_links_kg": 0.3,  # each of the hip yaw and hip roll links (motor housings), taken from the thigh
    "ankle_link_kg": 0.08,  # cardan link between ankle pitch and roll, taken from the foot
    "sole_kg": 0.25,  # sole plate below the compliance, taken from the foot
    "shoulder_link_kg": 0.1,  # link between shoulder pitch and roll, taken from the arm
    "lumbar_above_hip_m": 0.10,  # L4-L5 (pelvis yaw axis) above the hip joint line
    "hip_half_spacing_m": 0.086,  # hip joint centres at +-H*0.191/4 (half the bitrochanteric width)
    "shoulder_half_spacing_m": 0.21,  # glenohumeral centres at +-0.45*0.259*H
}


@dataclass(frozen=True)
class Segment:
    """A rigid body of the model: mass [kg], centre of mass [m] in the body frame, transverse inertia [kg m^2]."""

    mass: float
    com: tuple[float, float, float]
    transverse_inertia: float | None = None


def height(name: str) -> float:
    """A Drillis & Contini length [m] for H = 1.8 m."""
    return LENGTH_FRACTION[name] * HEIGHT_M


def segment_lengths() -> dict[str, float]:
    """Thigh, shank, arm (glenohumeral joint to wrist), trunk (L4-L5 to C7-T1) lengths [m]."""
    lumbar = height("hip_height") + ROBOT_ADJUSTMENTS["lumbar_above_hip_m"]
    return {
        "thigh": height("hip_height") - height("knee_height"),
        "shank": height("knee_height") - height("ankle_height"),
        "arm": height("upper_arm") + height("forearm"),
        "trunk": height("shoulder_height") - lumbar,
        "pelvis": ROBOT_ADJUSTMENTS["lumbar_above_hip_m"],
    }


def segments() -> dict[str, Segment]:
    """Expected mass and centre of mass of every body of ``johnnie.xml`` (left side; the right mirrors it)."""
    lengths = segment_lengths()
    adj = ROBOT_ADJUSTMENTS
    m = {k: v * MASS_KG for k, v in MASS_FRACTION.items()}
    thigh = m["thigh"] - 2 * adj["hip_links_kg"]
    foot = m["foot"] - adj["ankle_link_kg"] - adj["sole_kg"]
    arm = m["total_arm"] - adj["shoulder_link_kg"]
    trunk_len = lengths["trunk"]
    thorax_abdomen_z = (1.0 - COM_FRACTION_PROXIMAL["thorax_abdomen"]) * trunk_len
    lumbar = height("hip_height") + adj["lumbar_above_hip_m"]
    head_z = height("eye_height") - lumbar
    torso_mass = m["thorax"] + m["abdomen"] + m["head_neck"]
    torso_z = ((m["thorax"] + m["abdomen"]) * thorax_abdomen_z + m["head_neck"] * head_z) / torso_mass
    pelvis_z = (1.0 - COM_FRACTION_PROXIMAL["pelvis"]) * lengths["pelvis"]

    def gyration(name: str, length: float, mass: float) -> float:
        return mass * (GYRATION_FRACTION[name] * length) ** 2

    return {
        "pelvis": Segment(m["pelvis"], (0.0, 0.0, pelvis_z)),
        "torso": Segment(torso_mass, (0.0, 0.0, torso_z)),
        "hip_yaw_link_l": Segment(adj["hip_links_kg"], (0.0, 0.0, 0.0)),
        "hip_roll_link_l": Segment(adj["hip_links_kg"], (0.0, 0.0, 0.0)),
        "thigh_l": Segment(
            thigh,
            (0.0, 0.0, -COM_FRACTION_PROXIMAL["thigh"] * lengths["thigh"]),
            gyration("thigh", lengths["thigh"], thigh),
        ),
        "shank_l": Segment(
            m["leg"],
            (0.0, 0.0, -COM_FRACTION_PROXIMAL["leg"] * lengths["shank"]),
            gyration("leg", lengths["shank"], m["leg"]),
        ),
        "ankle_link_l": Segment(adj["ankle_link_kg"], (0.0, 0.0, 0.0)),
        "foot_l": Segment(foot, (0.0, 0.0, -0.0352)),
        "sole_l": Segment(adj["sole_kg"], (0.0, 0.0, 0.01)),
        "shoulder_link_l": Segment(adj["shoulder_link_kg"], (0.0, 0.0, 0.0)),
        "arm_l": Segment(
            arm,
            (0.0, 0.0, -COM_FRACTION_PROXIMAL["total_arm"] * lengths["arm"]),
            gyration("total_arm", lengths["arm"], arm),
        ),
    }


def box_inertia(mass: float, size: tuple[float, float, float]) -> np.ndarray:
    """Principal inertia [kg m^2] of a uniform box with full edge lengths ``size`` [m]."""
    x, y, z = size
    return mass / 12.0 * np.array([y * y + z * z, x * x + z * z, x * x + y * y])


if __name__ == "__main__":
    for k, v in segment_lengths().items():
        print(f"{k:10s} {v:.4f} m")
    total = 0.0
    for k, s in segments().items():
        mirrored = 2 if k.endswith("_l") else 1
        total += mirrored * s.mass
        print(f"{k:16s} m={s.mass:.4f} com={s.com} I_t={s.transverse_inertia}")
    print("total", total)
