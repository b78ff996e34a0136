"""Plant FMU: the thin pythonfmu wrapper around `vtol_physics.airframe.Airframe`."""

from __future__ import annotations

import math
from dataclasses import fields
from typing import Any

from vtol_fmi import POSITIVE, FmuModel, Var, VtolSlave, real
from vtol_physics.airframe import MIN_SUBSTEP, Airframe, AirframeParameters
from vtol_physics.rotors import AZIMUTHS_DEG, SPIN_CCW

_DEFAULTS = AirframeParameters()
_STATE = ("x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi", "p", "q", "r")
_INERTIA = ("Ixx", "Iyy", "Izz", "Ixy", "Ixz", "Iyz")
# Eq. 21, both stores attached: the Plant alone starts as the loaded aircraft of Table 1
_LOADED_MASS = 40.47
_LOADED_INERTIA = (12.5298, 1.6518, 14.0937, 0.0, 0.0855, 0.0)
_ROTOR_NAMES = ("front-right", "front-left", "rear-left", "rear-right")


def _rotor_text(i: int) -> str:
    """Where rotor i+1 sits and which way it spins (from rotors.py, the single source)."""
    azimuth = AZIMUTHS_DEG[i]
    cos, sin = math.cos(math.radians(azimuth)), math.sin(math.radians(azimuth))
    spin = "counter-clockwise" if SPIN_CCW[i] > 0 else "clockwise"
    return (
        f"rotor {i + 1} {_ROTOR_NAMES[i]}: azimuth {azimuth:+.0f} deg from body +x towards +y, hub at "
        f"arm_length*({cos:+.4f}, {sin:+.4f}, 0) in body axes, spins {spin} seen from above"
    )


def _rotors_text() -> str:
    return "; ".join(_rotor_text(i) for i in range(4))


DESCRIPTION = (
    "6-DOF airframe of the VTOL UAV in quadrotor mode: translation by Eq. 7 with the mass input, "
    "Newton-Euler rotation with the full inertia tensor input (entries as in Eq. 21, about the CoM, body "
    "axes), quaternion attitude with ZYX Euler outputs (Eq. 1), wind drag by Eq. 20, ground contact at "
    "z = 0, fixed RK4 sub-steps. Frames: inertial x, y horizontal, z up; body x forward, y left, z up. "
    "Rotors in an X, thrust k_lift*omega^2 along body +z, reaction torque k_drag*omega^2 about body z "
    f"against the spin: {_rotors_text()}."
)

_PARAMETER_TEXT = {
    "k_lift": ("N.s2/rad2", "Rotor thrust constant k: thrust = k_lift*omega^2 along body +z (Table 1)"),
    "k_drag": (
        "N.m.s2/rad2",
        (
            "Rotor reaction-torque constant h: torque = k_drag*omega^2 about body z, "
            "against the spin (Table 1)"
        ),
    ),
    "arm_length": ("m", "Distance of each rotor hub from the rotor-cross centre (Table 1, l_m)"),
    "g": ("m/s2", "Gravitational acceleration, along inertial -z"),
    "drag_coeff": ("1", "Drag coefficient c of Eq. 20"),
    "air_density": ("kg/m3", "Air density rho of Eq. 20"),
    "area_x": ("m2", "Frontal area S_x of Eq. 20, normal to body x"),
    "area_y": ("m2", "Side area S_y of Eq. 20, normal to body y"),
    "area_z": ("m2", "Planform area S_z of Eq. 20, normal to body z"),
    "drag_arm": (
        "m",
        "Moment arm l of Eq. 20: wind moment about body axis i = l * wind force along body axis i",
    ),
    "wind_drag_relative": (
        "1",
        (
            "false: Eq. 20 with W = wind velocity (as published); true: W = wind "
            "velocity minus the airframe's velocity (air-relative drag, adds damping)"
        ),
    ),
    "max_substep": ("s", "Longest fixed RK4 sub-step inside one communication step"),
    "x0": ("m", "Initial x of the rotor-cross centre, inertial"),
    "y0": ("m", "Initial y of the rotor-cross centre, inertial"),
    "z0": ("m", "Initial height z of the rotor-cross centre, inertial z up (0: on the ground)"),
    "phi0": ("rad", "Initial roll angle, ZYX Euler (Eq. 1)"),
    "theta0": ("rad", "Initial pitch angle, ZYX Euler (Eq. 1)"),
    "psi0": ("rad", "Initial yaw angle, ZYX Euler (Eq. 1)"),
    "vx0": ("m/s", "Initial velocity x, inertial"),
    "vy0": ("m/s", "Initial velocity y, inertial"),
    "vz0": ("m/s", "Initial velocity z, inertial z up"),
    "p0": ("rad/s", "Initial roll rate p, body x"),
    "q0": ("rad/s", "Initial pitch rate q, body y"),
    "r0": ("rad/s", "Initial yaw rate r, body z"),
}
_PARAMETER_BOUNDS = {
    "k_lift": POSITIVE,
    "k_drag": 0.0,
    "arm_length": POSITIVE,
    "g": 0.0,
    "drag_coeff": 0.0,
    "air_density": 0.0,
    "area_x": 0.0,
    "area_y": 0.0,
    "area_z": 0.0,
    "drag_arm": 0.0,
    "max_substep": MIN_SUBSTEP,
    "z0": 0.0,
}

_OUTPUT_TEXT = {
    "x": ("m", "Position x of the rotor-cross centre, inertial"),
    "y": ("m", "Position y of the rotor-cross centre, inertial"),
    "z": ("m", "Height z of the rotor-cross centre, inertial z up, never below 0"),
    "vx": ("m/s", "Velocity x of the rotor-cross centre, inertial"),
    "vy": ("m/s", "Velocity y of the rotor-cross centre, inertial"),
    "vz": ("m/s", "Velocity z of the rotor-cross centre, inertial z up"),
    "phi": ("rad", "Roll angle, ZYX Euler angles of Eq. 1 (body to inertial), in (-pi, pi]"),
    "theta": ("rad", "Pitch angle, ZYX Euler angles of Eq. 1 (body to inertial), in [-pi/2, pi/2]"),
    "psi": ("rad", "Yaw angle, ZYX Euler angles of Eq. 1 (body to inertial), continuous (unwrapped)"),
    "p": ("rad/s", "Roll rate p, angular velocity about body x"),
    "q": ("rad/s", "Pitch rate q, angular velocity about body y"),
    "r": ("rad/s", "Yaw rate r, angular velocity about body z"),
    "speed": ("m/s", "Magnitude of the inertial velocity (for Wind.airspeed)"),
}


def _variables() -> tuple[Var, ...]:
    inputs = [
        real(
            f"omega{i + 1}",
            "input",
            "rad/s",
            f"Speed of {_rotor_text(i)}; thrust k_lift*omega^2 (sign of omega ignored)",
        )
        for i in range(4)
    ]
    inputs.append(
        real(
            "mass",
            "input",
            "kg",
            "Total mass m of Eq. 7: airframe and attached stores (Eq. 8)",
            _LOADED_MASS,
            min=POSITIVE,
        )
    )
    axes = {"x": "x", "y": "y", "z": "z"}
    for name, start in zip(_INERTIA, _LOADED_INERTIA):
        row, col = axes[name[1]], axes[name[2]]
        kind = "moment of inertia" if row == col else "off-diagonal entry (minus the product of inertia)"
        inputs.append(
            real(
                name,
                "input",
                "kg.m2",
                f"Inertia matrix entry ({row},{col}) as printed in Eq. 21: {kind}, "
                "about the current CoM, body axes",
                start,
            )
        )
    inputs += [
        real(f"wind_{a}", "input", "m/s", f"Wind velocity component {a}, inertial (z up)") for a in "xyz"
    ]
    inputs += [
        real(
            f"com_{a}", "input", "m", f"Centre of mass position relative to the rotor-cross centre, body {a}"
        )
        for a in "xyz"
    ]
    parameters = []
    for f in fields(AirframeParameters):
        unit, text = _PARAMETER_TEXT[f.name]
        default = getattr(_DEFAULTS, f.name)
        if isinstance(default, bool):
            parameters.append(Var(f.name, "parameter", unit, text, default))
        else:
            parameters.append(
                real(f.name, "parameter", unit, text, default, min=_PARAMETER_BOUNDS.get(f.name))
            )
    outputs = [
        real(name, "output", *_OUTPUT_TEXT[name], getattr(_DEFAULTS, f"{name}0", 0.0))
        for name in (*_STATE, "speed")
    ]
    outputs.append(
        Var("on_ground", "output", "1", "True while resting on the ground (z = 0, held by the gear)", True)
    )
    return (*inputs, *parameters, *outputs)


class PlantModel(FmuModel):
    """The airframe as an FMU: inputs held over each step, state out after it."""

    VARIABLES = _variables()
    DESCRIPTION = DESCRIPTION

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self._airframe: Airframe | None = None
        self._refresh_on_set = True

    def refresh_after_set(self) -> None:
        self._publish_initial_state()

    def exit_initialization_mode(self) -> None:
        self._airframe = Airframe(AirframeParameters(**self.parameter_values()))
        self._refresh_on_set = False
        self._publish(self._airframe.state)

    def do_step(self, current_time: float, step_size: float) -> bool:
        self._publish(
            self._airframe.step(
                step_size,
                omega=(self.omega1, self.omega2, self.omega3, self.omega4),
                mass=self.mass,
                inertia=(self.Ixx, self.Iyy, self.Izz, self.Ixy, self.Ixz, self.Iyz),
                wind=(self.wind_x, self.wind_y, self.wind_z),
                com=(self.com_x, self.com_y, self.com_z),
            )
        )
        return True

    def _publish(self, state: Any) -> None:
        self.x, self.y, self.z = state.x, state.y, state.z
        self.vx, self.vy, self.vz = state.vx, state.vy, state.vz
        self.phi, self.theta, self.psi = state.phi, state.theta, state.psi
        self.p, self.q, self.r = state.p, state.q, state.r
        self.speed = state.speed
        self.on_ground = state.on_ground

    def _publish_initial_state(self) -> None:
        """Before initialisation ends, the outputs show the initial state the parameters give."""
        for name in _STATE:
            setattr(self, name, getattr(self, f"{name}0"))
        self.speed = math.sqrt(self.vx0**2 + self.vy0**2 + self.vz0**2)
        self.on_ground = self.z0 <= 0.0 and self.vz0 <= 0.0


class Plant(PlantModel, VtolSlave):
    """FMI 2.0, through pythonfmu (the FMI 3.0 Plant is built from PlantModel too)."""
