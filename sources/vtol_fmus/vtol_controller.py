"""Controller FMU: the thin pythonfmu wrapper around `vtol_physics.controller.Controller`."""

from __future__ import annotations

import math
from dataclasses import fields

from vtol_fmi import POSITIVE, CoreModel, Var, VtolSlave, real
from vtol_physics.controller import STRICTLY_POSITIVE, ControllerParameters, ControlOutput
from vtol_physics.controller import Controller as ControllerCore

_DEFAULTS = ControllerParameters()
_HOVER_OMEGA = math.sqrt(_DEFAULTS.mass_nominal * _DEFAULTS.g / (4.0 * _DEFAULTS.k_lift))

DESCRIPTION = (
    "Flight controller of the study (Fig. 4): a translational PID (Eq. 22 gains read as forces, N per m, "
    "N per m s, N s per m) gives the thrust (gravity feed-forward with the take-off mass, tilt compensated) "
    "and the roll and pitch set-points; a rotational PID (Eq. 23 gains read as angular accelerations times "
    "the nominal inertia, derivative on the error) gives the body torques (com_feedforward: re-trimmed "
    "for the CoM offset inputs, release-aware); the allocation gives the four rotor speeds within "
    "[omega_min, omega_max] with priorities roll/pitch, thrust, yaw, and anti-windup. "
    "The yaw error is wrapped to (-pi, pi]. Inputs: the Plant's state and the Trajectory's reference, same "
    "names. The output computed from the inputs at the start of a step is held until its end "
    "(docs/controller-gains.md)."
)

_PARAMETER_TEXT = {
    "Kp_t": (
        "N/m",
        ("Translational proportional gain (Eq. 22): force per metre of position error, each inertial axis"),
    ),
    "Ki_t": ("N/(m.s)", "Translational integral gain (Eq. 22): force per metre-second of integrated error"),
    "Kd_t": ("N.s/m", "Translational derivative gain (Eq. 22): force per m/s of velocity error"),
    "Kp_r": (
        "1/s2",
        (
            "Rotational proportional gain (Eq. 23): angular acceleration [rad/s2] per rad of Euler-angle "
            "error, times the nominal inertia gives the body torque"
        ),
    ),
    "Ki_r": ("1/s3", "Rotational integral gain (Eq. 23): angular acceleration per rad.s of integrated error"),
    "Kd_r": (
        "1/s",
        (
            "Rotational derivative gain (Eq. 23): angular acceleration per rad/s of error rate "
            "(set-point rate minus Euler-angle rate)"
        ),
    ),
    "mass_nominal": (
        "kg",
        (
            "Mass for the gravity feed-forward and the force-to-acceleration conversion (take-off "
            "mass, Table 1; the controller does not know when stores go)"
        ),
    ),
    "Ixx_nominal": ("kg.m2", "Nominal inertia about body x for the rotational PID (take-off tensor, Eq. 21)"),
    "Iyy_nominal": ("kg.m2", "Nominal inertia about body y for the rotational PID (take-off tensor, Eq. 21)"),
    "Izz_nominal": ("kg.m2", "Nominal inertia about body z for the rotational PID (take-off tensor, Eq. 21)"),
    "g": ("m/s2", "Gravitational acceleration, along inertial -z"),
    "k_lift": ("N.s2/rad2", "Rotor thrust constant k of the allocation: thrust = k_lift*omega^2 (Table 1)"),
    "k_drag": ("N.m.s2/rad2", "Rotor reaction-torque constant h of the allocation: k_drag*omega^2 (Table 1)"),
    "arm_length": ("m", "Rotor hub distance from the rotor-cross centre in the allocation (Table 1, l_m)"),
    "omega_min": ("rad/s", "Lowest rotor speed the allocation commands"),
    "omega_max": ("rad/s", "Highest rotor speed the allocation commands"),
    "tilt_max": (
        "rad",
        "Largest tilt of the thrust from the vertical that the roll/pitch set-points ask for",
    ),
    "com_feedforward": (
        "1",
        (
            "false: the paper's controller, rotors allocated about the rotor-cross centre; "
            "true: release-aware trim, the roll/pitch torques re-trimmed for the CoM "
            "offset inputs com_x, com_y (tau_x + com_y*thrust, tau_y - com_x*thrust)"
        ),
    ),
}
_STATE_TEXT = {
    "x": ("m", "Position x, inertial (from Plant.x)"),
    "y": ("m", "Position y, inertial (from Plant.y)"),
    "z": ("m", "Height z, inertial z up (from Plant.z)"),
    "vx": ("m/s", "Velocity x, inertial (from Plant.vx)"),
    "vy": ("m/s", "Velocity y, inertial (from Plant.vy)"),
    "vz": ("m/s", "Velocity z, inertial z up (from Plant.vz)"),
    "phi": ("rad", "Roll angle, ZYX Euler (Eq. 1) (from Plant.phi)"),
    "theta": ("rad", "Pitch angle, ZYX Euler (Eq. 1) (from Plant.theta)"),
    "psi": ("rad", "Yaw angle, ZYX Euler (Eq. 1), wrapped or not (from Plant.psi)"),
    "p": ("rad/s", "Roll rate p about body x (from Plant.p)"),
    "q": ("rad/s", "Pitch rate q about body y (from Plant.q)"),
    "r": ("rad/s", "Yaw rate r about body z (from Plant.r)"),
    "x_ref": ("m", "Reference position x, inertial (from Trajectory.x_ref)"),
    "y_ref": ("m", "Reference position y, inertial (from Trajectory.y_ref)"),
    "z_ref": ("m", "Reference height z, inertial z up (from Trajectory.z_ref)"),
    "psi_ref": ("rad", "Reference heading, wrapped or not (from Trajectory.psi_ref)"),
    "vx_ref": ("m/s", "Reference velocity x, inertial (from Trajectory.vx_ref)"),
    "vy_ref": ("m/s", "Reference velocity y, inertial (from Trajectory.vy_ref)"),
    "vz_ref": ("m/s", "Reference velocity z, inertial z up (from Trajectory.vz_ref)"),
    "r_ref": ("rad/s", "Reference heading rate d(psi_ref)/dt (from Trajectory.r_ref)"),
    "com_x": (
        "m",
        (
            "CoM offset from the rotor-cross centre, body x (from PayloadRelease.com_x); read only "
            "with com_feedforward"
        ),
    ),
    "com_y": (
        "m",
        (
            "CoM offset from the rotor-cross centre, body y (from PayloadRelease.com_y); read only "
            "with com_feedforward"
        ),
    ),
}
_OUTPUT_TEXT = {
    "omega1": ("rad/s", "Speed command of rotor 1 (front-right, counter-clockwise; vtol_physics/rotors.py)"),
    "omega2": ("rad/s", "Speed command of rotor 2 (front-left, clockwise)"),
    "omega3": ("rad/s", "Speed command of rotor 3 (rear-left, counter-clockwise)"),
    "omega4": ("rad/s", "Speed command of rotor 4 (rear-right, clockwise)"),
    "thrust": ("N", "Total rotor thrust the commanded speeds deliver, along body +z"),
    "torque_x": (
        "N.m",
        (
            "Rotor torque about body x the commanded speeds deliver (after saturation), about "
            "the rotor-cross centre"
        ),
    ),
    "torque_y": (
        "N.m",
        (
            "Rotor torque about body y the commanded speeds deliver (after saturation), about "
            "the rotor-cross centre"
        ),
    ),
    "torque_z": ("N.m", "Rotor torque about body z the commanded speeds deliver (after saturation)"),
    "phi_setpoint": ("rad", "Roll set-point from the translational PID, ZYX Euler (Eq. 1)"),
    "theta_setpoint": ("rad", "Pitch set-point from the translational PID, ZYX Euler (Eq. 1)"),
}
_OUTPUT_START = {
    "omega1": _HOVER_OMEGA,
    "omega2": _HOVER_OMEGA,
    "omega3": _HOVER_OMEGA,
    "omega4": _HOVER_OMEGA,
    "thrust": _DEFAULTS.mass_nominal * _DEFAULTS.g,
}


_MAXIMUM = {"tilt_max": math.nextafter(0.5 * math.pi, 0.0)}  # below pi/2


def _parameter(name: str) -> Var:
    """A parameter with its default: a Boolean switch, or a Real that is never negative (and for some
    never zero, or below a maximum)."""
    default = getattr(_DEFAULTS, name)
    if isinstance(default, bool):
        return Var(name, "parameter", *_PARAMETER_TEXT[name], default)
    return real(
        name,
        "parameter",
        *_PARAMETER_TEXT[name],
        default,
        min=POSITIVE if name in STRICTLY_POSITIVE else 0.0,
        max=_MAXIMUM.get(name),
    )


def _variables() -> tuple[Var, ...]:
    inputs = [real(name, "input", unit, text) for name, (unit, text) in _STATE_TEXT.items()]
    parameters = [_parameter(f.name) for f in fields(ControllerParameters)]
    outputs = [
        real(name, "output", unit, text, _OUTPUT_START.get(name, 0.0))
        for name, (unit, text) in _OUTPUT_TEXT.items()
    ]
    return (*inputs, *parameters, *outputs)


class ControllerModel(CoreModel):
    """The flight controller as an FMU: the inputs at the start of a step give the output at its end."""

    VARIABLES = _variables()
    DESCRIPTION = DESCRIPTION

    def make_core(self) -> ControllerCore:
        return ControllerCore(ControllerParameters(**self.parameter_values()))

    def publish_start(self, core: ControllerCore) -> None:
        self._publish(core.reset(self._start_time, self, self, self))

    def do_step(self, current_time: float, step_size: float) -> bool:
        self._publish(self._core.update(current_time, step_size, self, self, self))
        return True

    def _publish(self, out: ControlOutput) -> None:
        (
            self.omega1,
            self.omega2,
            self.omega3,
            self.omega4,
            self.thrust,
            self.torque_x,
            self.torque_y,
            self.torque_z,
            self.phi_setpoint,
            self.theta_setpoint,
        ) = out


class Controller(ControllerModel, VtolSlave):
    """FMI 2.0, through pythonfmu (the FMI 3.0 Controller is built from ControllerModel too)."""
