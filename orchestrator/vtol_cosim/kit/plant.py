"""The Plant's kit (`BENCHES`): hover, free fall, torque-free rotation with the full tensor, a mass step.

References are closed forms written here, from the contract alone (Table 1: k = 1.2 N s^2/rad^2,
g = 9.80665 m/s^2; Eq. 21's tensors; frames and ZYX Euler angles as the contract states): the
hover speed sqrt(m g / 4 k) holds the aircraft still, free fall is z0 - g t^2 / 2, a rigid body
free of torque keeps its inertial angular momentum R J w and its energy w.J w / 2 (J the full
tensor as Eq. 21 prints it), and thrust T over the released mass m' accelerates it by T / m' - g.
The bench sets the initial-state parameters z0, p0, q0, r0 of the contract.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from vtol_cosim.kit.harness import Candidate, Flown, Member, fly
from vtol_cosim.kit.report import Check

G, K_LIFT = 9.80665, 1.2
BOTH = {"mass": 40.47, "Ixx": 12.5298, "Iyy": 1.6518, "Izz": 14.0937, "Ixy": 0.0, "Ixz": 0.0855, "Iyz": 0.0}
LEFT_ONLY = {"Ixx": 10.4760, "Iyy": 1.4343, "Izz": 11.8535, "Ixy": 0.3404, "Ixz": 0.0572, "Iyz": 0.1771}
STILL_AIR = {"wind_x": 0.0, "wind_y": 0.0, "wind_z": 0.0, "com_x": 0.0, "com_y": 0.0, "com_z": 0.0}
STEP = 0.01


def _rotors(omega: float) -> dict[str, float]:
    return {f"omega{i}": omega for i in range(1, 5)}


def hover_speed(mass: float) -> float:
    return math.sqrt(mass * G / (4.0 * K_LIFT))


def _plant(candidate: Candidate, values: dict, stop: float) -> Flown:
    member = Member("Plant", candidate.replacement.fmu, {**STILL_AIR, **BOTH, **values})
    return fly([member], [], stop, STEP, candidate)


def rotation(phi: np.ndarray, theta: np.ndarray, psi: np.ndarray) -> np.ndarray:
    """Body-to-inertial rotation matrices of ZYX Euler angles (Eq. 1), one per sample."""
    c, s = np.cos, np.sin
    return np.stack(
        [
            np.stack(
                [
                    c(theta) * c(psi),
                    s(phi) * s(theta) * c(psi) - c(phi) * s(psi),
                    c(phi) * s(theta) * c(psi) + s(phi) * s(psi),
                ],
                -1,
            ),
            np.stack(
                [
                    c(theta) * s(psi),
                    s(phi) * s(theta) * s(psi) + c(phi) * c(psi),
                    c(phi) * s(theta) * s(psi) - s(phi) * c(psi),
                ],
                -1,
            ),
            np.stack([-s(theta), s(phi) * c(theta), c(phi) * c(theta)], -1),
        ],
        -2,
    )


def tensor(entries: dict[str, float]) -> np.ndarray:
    """The inertia matrix as Eq. 21 prints it, from the contract's six entries."""
    e = entries
    return np.array(
        [[e["Ixx"], e["Ixy"], e["Ixz"]], [e["Ixy"], e["Iyy"], e["Iyz"]], [e["Ixz"], e["Iyz"], e["Izz"]]]
    )


def hover(candidate: Candidate, ours: dict[str, Path]) -> list[Check]:
    """Hover equilibrium: the hover speed holds the aircraft still."""
    found = []
    hover = _plant(candidate, {**_rotors(hover_speed(BOTH["mass"])), "z0": 10.0}, 10.0)
    found.append(
        Check(
            "hover equilibrium: altitude drift over 10 s",
            float(np.max(np.abs(hover["Plant.z"] - 10.0))),
            1e-6,
            "m",
            "sqrt(m g / 4 k) per rotor holds z = 10 m",
        )
    )
    attitude = np.max(np.abs(np.stack([hover["Plant.phi"], hover["Plant.theta"], hover["Plant.psi"]])))
    found.append(
        Check("hover equilibrium: attitude drift", float(attitude), 1e-9, "rad", "equal speeds: no torque")
    )
    return found


def free_fall(candidate: Candidate, ours: dict[str, Path]) -> list[Check]:
    """Free fall from 100 m, rotors stopped, still air."""
    found = []
    fall = _plant(candidate, {**_rotors(0.0), "z0": 100.0}, 3.0)
    t = fall.time
    found.append(
        Check(
            "free fall: altitude error over 3 s",
            float(np.max(np.abs(fall["Plant.z"] - (100.0 - G * t**2 / 2)))),
            1e-6,
            "m",
            "z0 - g t^2 / 2",
        )
    )
    found.append(
        Check(
            "free fall: vertical speed error",
            float(np.max(np.abs(fall["Plant.vz"] + G * t))),
            1e-6,
            "m/s",
            "-g t",
        )
    )
    return found


def torque_free(candidate: Candidate, ours: dict[str, Path]) -> list[Check]:
    """Torque-free rotation with Eq. 21's one-store tensor (every product of inertia non-zero)."""
    found = []
    w0 = (0.4, 0.3, -0.2)
    spin = _plant(
        candidate, {**_rotors(0.0), **LEFT_ONLY, "z0": 1000.0, "p0": w0[0], "q0": w0[1], "r0": w0[2]}, 5.0
    )
    J = tensor(LEFT_ONLY)
    w = np.stack([spin["Plant.p"], spin["Plant.q"], spin["Plant.r"]], -1)
    R = rotation(spin["Plant.phi"], spin["Plant.theta"], spin["Plant.psi"])
    L = np.einsum("nij,jk,nk->ni", R, J, w)
    energy = 0.5 * np.einsum("ni,ij,nj->n", w, J, w)
    found.append(
        Check(
            "torque-free rotation, full tensor (Eq. 21, one store): angular momentum drift over 5 s",
            float(np.max(np.linalg.norm(L - L[0], axis=1)) / np.linalg.norm(L[0])),
            1e-6,
            "(relative)",
            "R J w conserved, J with all products of inertia",
        )
    )
    found.append(
        Check(
            "torque-free rotation: kinetic energy drift",
            float(np.max(np.abs(energy / energy[0] - 1.0))),
            1e-6,
            "(relative)",
            "w.J w / 2 conserved",
        )
    )
    found.append(
        Check(
            "torque-free rotation: body rates change (the tensor couples the axes)",
            float(np.max(np.abs(w - w[0]))),
            1e-3,
            "rad/s",
            "Euler's equations move w",
            relation=">=",
        )
    )
    return found


def mass_step(candidate: Candidate, ours: dict[str, Path]) -> list[Check]:
    """Both stores released at 1 s (our PayloadRelease feeds mass and tensor) under hover thrust."""
    found = []
    members = [
        Member(
            "PayloadRelease",
            ours["PayloadRelease"],
            {"t_release_right": 1.0, "t_release_left": 1.0},
            events=("t_release_right", "t_release_left"),
        ),
        Member("Plant", candidate.replacement.fmu, {**STILL_AIR, **_rotors(hover_speed(40.47)), "z0": 10.0}),
    ]
    wires = [(f"PayloadRelease.{n}", f"Plant.{n}") for n in BOTH]
    step = fly(members, wires, 3.0, STEP, candidate)
    t = step.time
    a = 40.47 * G / 32.47 - G
    expected = 10.0 + 0.5 * a * np.clip(t - 1.0, 0.0, None) ** 2
    found.append(
        Check(
            "mass step 40.47 -> 32.47 kg at 1 s: altitude error over 3 s",
            float(np.max(np.abs(step["Plant.z"] - expected))),
            1e-6,
            "m",
            f"z = 10 + (T / m' - g) (t - 1)^2 / 2, T / m' - g = {a:.4f} m/s^2",
        )
    )
    return found


BENCHES = (hover, free_fall, torque_free, mass_step)
