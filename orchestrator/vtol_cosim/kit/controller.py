"""The Controller's kit: hover trim, step responses, saturation and anti-windup with our Plant.

The bench: the Controller under test and our Plant (take-off mass and Eq. 21 tensor, still air),
constant references bound to the Controller's reference inputs, Jacobi at 10 ms. References:
the hover speed sqrt(m g / 4 k) (Table 1); the altitude step against the linear closed loop of
Eq. 22 read as forces, m z'' = Kp e + Ki int(e) - Kd z' (poles of m s^3 + Kd s^2 + Kp s + Ki);
the yaw step against Eq. 23 read as angular accelerations, psi'' = Kp e + Ki int(e) - Kd psi';
rotor speeds within the contract's [omega_min, omega_max] = [0, 13] rad/s while a 50 m climb
saturates them, and (anti-windup) an overshoot of that climb no larger than the unsaturated
linear closed loop's.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.signal import lsim

from vtol_cosim.kit.harness import Candidate, Member, fly
from vtol_cosim.kit.plant import BOTH, STILL_AIR, hover_speed
from vtol_cosim.kit.report import Check

STATE = ("x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi", "p", "q", "r")
ROTORS = ("omega1", "omega2", "omega3", "omega4")
KP_T, KI_T, KD_T, KP_R, KI_R, KD_R = 25.0, 8.0, 110.0, 2.0, 0.1, 5.0  # Eqs. 22-23
OMEGA_MAX = 13.0


def _fly(candidate: Candidate, ours: dict[str, Path], reference: dict[str, float], stop: float):
    refs = {
        "x_ref": 0.0,
        "y_ref": 0.0,
        "z_ref": 10.0,
        "psi_ref": 0.0,
        "vx_ref": 0.0,
        "vy_ref": 0.0,
        "vz_ref": 0.0,
        "r_ref": 0.0,
        "com_x": 0.0,
        "com_y": 0.0,
        **reference,
    }
    members = [
        Member("Controller", candidate.replacement.fmu, refs),
        Member("Plant", ours["Plant"], {**STILL_AIR, **BOTH, "z0": 10.0}),
    ]
    wires = [(f"Plant.{n}", f"Controller.{n}") for n in STATE] + [
        (f"Controller.{n}", f"Plant.{n}") for n in ROTORS
    ]
    return fly(members, wires, stop, 0.01, candidate)


def _linear(t: np.ndarray, m: float, kp: float, ki: float, kd: float) -> np.ndarray:
    """Unit step response of (kp s + ki) / (m s^3 + kd s^2 + kp s + ki)."""
    return lsim(([kp, ki], [m, kd, kp, ki]), np.ones_like(t), t)[1]


def hover_trim(candidate: Candidate, ours: dict[str, Path]) -> list[Check]:
    """References held at the Plant's start: nothing moves, the rotors at hover speed."""
    hover = _fly(candidate, ours, {}, 20.0)
    speeds = np.stack([hover[f"Controller.{n}"] for n in ROTORS])
    return [
        Check(
            "hover trim: altitude drift over 20 s",
            float(np.max(np.abs(hover["Plant.z"] - 10.0))),
            1e-3,
            "m",
            "references held: no motion",
        ),
        Check(
            "hover trim: rotor speeds",
            float(np.max(np.abs(speeds[:, -1] / hover_speed(40.47) - 1.0))),
            1e-3,
            "(relative)",
            f"sqrt(m g / 4 k) = {hover_speed(40.47):.4f} rad/s",
        ),
    ]


def altitude_step(candidate: Candidate, ours: dict[str, Path]) -> list[Check]:
    """A 1 m climb against Eq. 22's linear closed loop."""
    climb = _fly(candidate, ours, {"z_ref": 11.0}, 40.0)
    z_lin = 10.0 + _linear(climb.time, 40.47, KP_T, KI_T, KD_T)
    return [
        Check(
            "altitude step 10 -> 11 m: deviation from Eq. 22's closed loop over 40 s",
            float(np.max(np.abs(climb["Plant.z"] - z_lin))),
            0.02,
            "m",
            "m z'' = Kp e + Ki int(e) - Kd z'",
        )
    ]


def yaw_step(candidate: Candidate, ours: dict[str, Path]) -> list[Check]:
    """A 0.3 rad turn against Eq. 23's linear closed loop."""
    yaw = _fly(candidate, ours, {"psi_ref": 0.3}, 40.0)
    psi_lin = 0.3 * _linear(yaw.time, 1.0, KP_R, KI_R, KD_R)
    return [
        Check(
            "yaw step 0 -> 0.3 rad: deviation from Eq. 23's closed loop over 40 s",
            float(np.max(np.abs(yaw["Plant.psi"] - psi_lin))),
            0.01,
            "rad",
            "psi'' = Kp e + Ki int(e) - Kd psi'",
        )
    ]


def x_step(candidate: Candidate, ours: dict[str, Path]) -> list[Check]:
    """A 1 m step along inertial x: through the attitude loop, in the contract's frames."""
    aside = _fly(candidate, ours, {"x_ref": 1.0}, 40.0)
    return [
        Check(
            "x step 0 -> 1 m: error after 40 s",
            float(abs(aside["Plant.x"][-1] - 1.0)),
            0.02,
            "m",
            "tilts towards +x (frames of the contract) and settles",
        ),
        Check(
            "x step: peak pitch",
            float(np.max(np.abs(aside["Plant.theta"]))),
            np.radians(30.0),
            "rad",
            "tilt_max = 30 deg",
        ),
    ]


def saturated_climb(candidate: Candidate, ours: dict[str, Path]) -> list[Check]:
    """A 50 m climb: the rotors saturate; the limits hold and the integrators do not wind up."""
    saturated = _fly(candidate, ours, {"z_ref": 60.0}, 60.0)
    speeds = np.stack([saturated[f"Controller.{n}"] for n in ROTORS])
    linear_overshoot = float(50.0 * (np.max(_linear(saturated.time, 40.47, KP_T, KI_T, KD_T)) - 1.0))
    return [
        Check(
            "50 m climb: highest rotor speed",
            float(np.max(speeds)),
            OMEGA_MAX + 1e-9,
            "rad/s",
            "omega_max = 13 rad/s",
        ),
        Check(
            "50 m climb: the rotors saturate (the test is one)",
            float(np.max(speeds)),
            OMEGA_MAX - 1e-6,
            "rad/s",
            "the demand exceeds omega_max",
            relation=">=",
        ),
        Check(
            "50 m climb: lowest rotor speed",
            float(np.min(speeds)),
            0.0,
            "rad/s",
            "omega_min = 0",
            relation=">=",
        ),
        Check(
            "anti-windup: overshoot of the 50 m climb",
            float(np.max(saturated["Plant.z"]) - 60.0),
            linear_overshoot,
            "m",
            "the unsaturated closed loop of Eq. 22 overshoots this much; an integrator winding up "
            "while the rotors saturate adds to it",
        ),
    ]


BENCHES = (hover_trim, altitude_step, yaw_step, x_step, saturated_climb)
