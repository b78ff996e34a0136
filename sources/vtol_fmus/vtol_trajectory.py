"""Trajectory FMU: the thin pythonfmu wrapper around `vtol_physics.trajectory.Trajectory`."""

from __future__ import annotations

from dataclasses import fields

from vtol_fmi import POSITIVE, CoreModel, Var, VtolSlave, real
from vtol_physics.trajectory import Reference, TrajectoryParameters
from vtol_physics.trajectory import Trajectory as TrajectoryCore

_DEFAULTS = TrajectoryParameters()

DESCRIPTION = (
    "Mission reference of the study (Section II, Fig. 5): vertical take-off in quadrotor mode from the "
    "origin, a climb on an outward spiral, then a circle at fixed altitude about the take-off point, "
    "counter-clockwise seen from above, on it from circle_start_time; position, velocity and acceleration "
    "continuous (quintic smoothsteps, C2). Heading optionally along the path. Inertial frame, z up; the "
    "output at each communication point is the reference at that time (docs/trajectory.md)."
)

_PARAMETER_TEXT = {
    "takeoff_altitude": ("m", "Height reached by the vertical take-off, inertial z up"),
    "takeoff_duration": ("s", "Duration of the vertical take-off, from t = 0"),
    "altitude": ("m", "Height of the circle, inertial z up"),
    "radius": ("m", "Radius of the circle about the take-off point (inertial x = y = 0)"),
    "circle_start_time": ("s", "Time from which the reference is on the circle (end of the climb)"),
    "circle_period": ("s", "Time for one lap of the circle (counter-clockwise seen from above)"),
    "heading_along_path": (
        "1",
        (
            "true: heading turns from +x to the circle's tangent during the climb; "
            "false: psi_ref = 0 throughout"
        ),
    ),
}
_OUTPUT_TEXT = {
    "x_ref": ("m", "Reference position x, inertial"),
    "y_ref": ("m", "Reference position y, inertial"),
    "z_ref": ("m", "Reference height z, inertial z up"),
    "psi_ref": ("rad", "Reference heading (ZYX yaw, Eq. 1), continuous (unwrapped)"),
    "vx_ref": ("m/s", "Reference velocity x, inertial"),
    "vy_ref": ("m/s", "Reference velocity y, inertial"),
    "vz_ref": ("m/s", "Reference velocity z, inertial z up"),
    "r_ref": ("rad/s", "Reference heading rate d(psi_ref)/dt (the body yaw rate r in level flight)"),
}


# circle_start_time must also come after takeoff_duration, which no bound can say
_POSITIVE = {"takeoff_duration", "circle_period", "circle_start_time"}


def _variables() -> tuple[Var, ...]:
    parameters = []
    for f in fields(TrajectoryParameters):
        unit, text = _PARAMETER_TEXT[f.name]
        default = getattr(_DEFAULTS, f.name)
        if isinstance(default, bool):
            parameters.append(Var(f.name, "parameter", unit, text, default))
        else:
            minimum = POSITIVE if f.name in _POSITIVE else 0.0
            parameters.append(real(f.name, "parameter", unit, text, default, min=minimum))
    outputs = [real(name, "output", unit, text) for name, (unit, text) in _OUTPUT_TEXT.items()]
    return (*parameters, *outputs)


class TrajectoryModel(CoreModel):
    """The mission reference as an FMU: the reference at each communication point."""

    VARIABLES = _variables()
    DESCRIPTION = DESCRIPTION

    def make_core(self) -> TrajectoryCore:
        return TrajectoryCore(TrajectoryParameters(**self.parameter_values()))

    def publish_start(self, core: TrajectoryCore) -> None:
        self._publish(core.at(self._start_time))

    def do_step(self, current_time: float, step_size: float) -> bool:
        self._publish(self._core.at(current_time + step_size))
        return True

    def _publish(self, ref: Reference) -> None:
        self.x_ref, self.y_ref, self.z_ref, self.psi_ref = ref.x_ref, ref.y_ref, ref.z_ref, ref.psi_ref
        self.vx_ref, self.vy_ref, self.vz_ref, self.r_ref = ref.vx_ref, ref.vy_ref, ref.vz_ref, ref.r_ref


class Trajectory(TrajectoryModel, VtolSlave):
    """FMI 2.0, through pythonfmu (the FMI 3.0 Trajectory is built from TrajectoryModel too)."""
