"""The Controller core: the cascaded PID of Fig. 4 with rotor allocation (docs/controller-gains.md).

Reading of the published gains (the one under which Eqs. 22-23 give the paper's excursions with a
stable, well-damped attitude loop; derivation in docs/controller-gains.md):
- translational PID (Eq. 22) acts as a *force*: F = Kp_t e + Ki_t int(e) + Kd_t de/dt [N] per
  inertial axis, e = position reference - position, de/dt = velocity reference - velocity.
  Thrust T = (mass_nominal g + F_z) / (cos phi cos theta); the horizontal forces, divided by
  mass_nominal, are the accelerations the roll and pitch set-points tilt the thrust for.
- rotational PID (Eq. 23) acts as an *angular acceleration*: tau = I_nominal (Kp_r e + Ki_r int(e)
  + Kd_r de/dt) per axis [N m], e = Euler-angle set-point - Euler angle, with the derivative on the
  error: the set-point rate (a backward difference between communication points) enters it.
  The yaw error is wrapped to (-pi, pi]; psi_ref may be unwrapped.
The gravity feed-forward uses the take-off mass and the take-off inertia: the controller does not
know when the stores go; its integrators take up the difference.

Release-aware trim (`com_feedforward`, off by default: the paper's controller): the controller reads
the CoM offset from the rotor-cross centre (PayloadRelease's `com_x`, `com_y`, which say which store
left) and re-trims the allocation for it. The rotors push at the rotor-cross centre, so the torque
they must give there is the demanded torque about the CoM plus c x (0, 0, T):
tau_x + c_y T, tau_y - c_x T. At hover this is the closed-form thrust split that zeroes the moment
about the CoM, rotor i at (x_i, y_i): T_i = T/4 (1 + (c_x x_i + c_y y_i) / d^2), d = l_m / sqrt(2).

Saturation, in order of priority: roll/pitch torque (scaled down if the rotor-speed range cannot
hold it), then thrust (shifted into the range left), then yaw torque (scaled into what remains);
the horizontal acceleration is limited to tilt the thrust at most `tilt_max`. Anti-windup: an
integrator stops while its channel is limited and its error pushes further into the limit.

The output computed from the inputs at time t is held over the next step (no direct feedthrough).
Plain floats: this runs every communication step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import NamedTuple, Protocol

from .rotors import RotorLayout

TWO_PI = 2.0 * math.pi
STANDARD_GRAVITY = 9.80665
SETPOINT_RATE_MIN_INTERVAL = 1e-9  # s: shorter intervals keep the previous set-point rate


# The parameters that must be above zero (the rest only not below it); the FMU declares them so.
STRICTLY_POSITIVE = (
    "mass_nominal",
    "Ixx_nominal",
    "Iyy_nominal",
    "Izz_nominal",
    "k_lift",
    "k_drag",
    "arm_length",
    "omega_max",
    "tilt_max",
)


@dataclass(frozen=True)
class ControllerParameters:
    """Gains (Eqs. 22-23, in the units of the reading above), nominal plant, rotors and limits."""

    Kp_t: float = 25.0  # N/m
    Ki_t: float = 8.0  # N/(m s)
    Kd_t: float = 110.0  # N s/m
    Kp_r: float = 2.0  # 1/s^2   (rad/s^2 per rad)
    Ki_r: float = 0.1  # 1/s^3   (rad/s^2 per rad s)
    Kd_r: float = 5.0  # 1/s     (rad/s^2 per rad/s)
    mass_nominal: float = 40.47  # kg, take-off mass (Table 1)
    Ixx_nominal: float = 12.5298  # kg m^2, take-off inertia (Eq. 21, both stores)
    Iyy_nominal: float = 1.6518
    Izz_nominal: float = 14.0937
    g: float = STANDARD_GRAVITY  # m/s^2
    k_lift: float = 1.2  # N s^2/rad^2 (Table 1, k)
    k_drag: float = 0.083  # N m s^2/rad^2 (Table 1, h)
    arm_length: float = 0.5  # m (Table 1, l_m)
    omega_min: float = 0.0  # rad/s
    omega_max: float = 13.0  # rad/s: thrust-to-weight 2.0 at take-off mass
    tilt_max: float = math.radians(30.0)  # rad, largest tilt of the thrust the set-points ask for
    com_feedforward: bool = False  # True: trim the allocation for the CoM offset input (the paper: False)

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not math.isfinite(value):
                raise ValueError(f"Controller parameter {f.name} must be finite, got {value!r}")
            if value < 0.0:
                raise ValueError(f"Controller parameter {f.name} must be >= 0, got {value!r}")
        for name in STRICTLY_POSITIVE:
            if getattr(self, name) <= 0.0:
                raise ValueError(f"Controller parameter {name} must be > 0, got {getattr(self, name)!r}")
        if self.omega_min >= self.omega_max:
            raise ValueError(
                f"Controller parameter omega_min ({self.omega_min!r} rad/s) must be below "
                f"omega_max ({self.omega_max!r} rad/s)"
            )
        if self.tilt_max >= 0.5 * math.pi:
            raise ValueError(f"Controller parameter tilt_max must be below pi/2 rad, got {self.tilt_max!r}")


class VehicleState(Protocol):
    """The Plant's outputs the controller reads (names as on the Plant FMU)."""

    x: float
    y: float
    z: float
    vx: float
    vy: float
    vz: float
    phi: float
    theta: float
    psi: float
    p: float
    q: float
    r: float


class ReferenceInput(Protocol):
    """The Trajectory's outputs the controller reads (names as on the Trajectory FMU); read only, so
    that a frozen `trajectory.Reference` is one."""

    @property
    def x_ref(self) -> float: ...

    @property
    def y_ref(self) -> float: ...

    @property
    def z_ref(self) -> float: ...

    @property
    def psi_ref(self) -> float: ...

    @property
    def vx_ref(self) -> float: ...

    @property
    def vy_ref(self) -> float: ...

    @property
    def vz_ref(self) -> float: ...

    @property
    def r_ref(self) -> float: ...


class CentreOfMass(Protocol):
    """PayloadRelease's CoM offset from the rotor-cross centre [m, body axes] (names as on that FMU)."""

    com_x: float
    com_y: float


class ControlOutput(NamedTuple):
    """Rotor speeds [rad/s], the wrench they deliver after saturation [N, N m, body], set-points [rad]."""

    omega1: float
    omega2: float
    omega3: float
    omega4: float
    thrust: float
    torque_x: float  # about the rotor-cross centre (the CoM unless com_feedforward trims for an offset)
    torque_y: float
    torque_z: float
    phi_setpoint: float
    theta_setpoint: float


class Allocation(NamedTuple):
    """Rotor speeds [rad/s], the thrust they deliver [N] and the factors the torques were scaled by."""

    omega1: float
    omega2: float
    omega3: float
    omega4: float
    thrust: float
    attitude_scale: float  # roll and pitch torque delivered / demanded
    yaw_scale: float  # yaw torque delivered / demanded


def wrap_angle(angle: float) -> float:
    """`angle` shifted by a multiple of 2 pi into (-pi, pi]."""
    wrapped = math.fmod(angle, TWO_PI)
    if wrapped > math.pi:
        wrapped -= TWO_PI
    elif wrapped <= -math.pi:
        wrapped += TWO_PI
    return wrapped


def trimmed_torques(
    tau_x: float, tau_y: float, thrust: float, com_x: float, com_y: float
) -> tuple[float, float]:
    """Roll and pitch torques about the rotor-cross centre that give (tau_x, tau_y) about a CoM at
    (com_x, com_y) from it while the rotors push `thrust` along body z: tau + c x (0, 0, T)."""
    return tau_x + com_y * thrust, tau_y - com_x * thrust


class Controller:
    """The cascade with its integrators and set-point history; `update` once per communication step."""

    def __init__(self, params: ControllerParameters = ControllerParameters()) -> None:
        self.params = params
        self.rotors = RotorLayout(params.arm_length, params.k_lift, params.k_drag)
        self._tan_tilt_max = math.tan(params.tilt_max)
        self._cos_tilt_max = math.cos(params.tilt_max)
        self._lo = params.omega_min * params.omega_min
        self._hi = params.omega_max * params.omega_max
        self.integrals = [0.0] * 6  # int(e) of x, y, z [m s] and phi, theta, psi [rad s]
        self._setpoints = (0.0, 0.0)
        self._setpoint_rates = (0.0, 0.0)
        self._setpoint_time = -math.inf

    def reset(
        self, t: float, state: VehicleState, ref: ReferenceInput, com: CentreOfMass | None = None
    ) -> ControlOutput:
        """Clear the integrators, start the set-point history at time t and return the output there."""
        self.integrals = [0.0] * 6
        self._setpoint_time = -math.inf
        self._setpoint_rates = (0.0, 0.0)
        return self.update(t, 0.0, state, ref, com)

    def set_history(
        self, integrals: list[float], setpoints: tuple[float, float], setpoint_time: float
    ) -> None:
        """Put the error integrals and the last set-points (and their time) where a caller wants them:
        a solver that owns the controller's state evaluates the law at states of its choosing."""
        self.integrals = list(integrals)
        self._setpoints = setpoints
        self._setpoint_time = setpoint_time

    def update(
        self, t: float, h: float, state: VehicleState, ref: ReferenceInput, com: CentreOfMass | None = None
    ) -> ControlOutput:
        """The output for the inputs at time t; then integrate the errors over the step h [s].
        `com` is read only with `com_feedforward` (None: no offset)."""
        prm = self.params
        g, mass = prm.g, prm.mass_nominal
        ix, iy, iz, iphi, itheta, ipsi = self.integrals
        # -- translational PID: forces [N], inertial axes
        ex, ey, ez = ref.x_ref - state.x, ref.y_ref - state.y, ref.z_ref - state.z
        kp, ki, kd = prm.Kp_t, prm.Ki_t, prm.Kd_t
        ax = (kp * ex + ki * ix + kd * (ref.vx_ref - state.vx)) / mass
        ay = (kp * ey + ki * iy + kd * (ref.vy_ref - state.vy)) / mass
        fz = g + (kp * ez + ki * iz + kd * (ref.vz_ref - state.vz)) / mass
        vertical = max(fz, 0.0)
        horizontal = math.sqrt(ax * ax + ay * ay)
        tilt_limited = horizontal > vertical * self._tan_tilt_max
        if tilt_limited:
            scale = vertical * self._tan_tilt_max / horizontal
            ax, ay = ax * scale, ay * scale
        # -- roll and pitch set-points that tilt the thrust towards (ax, ay, fz), heading psi
        phi, theta, psi = state.phi, state.theta, state.psi
        cpsi, spsi = math.cos(psi), math.sin(psi)
        forward = ax * cpsi + ay * spsi
        left = -ax * spsi + ay * cpsi
        theta_sp = math.atan2(forward, vertical)
        phi_sp = math.atan2(-left, math.sqrt(forward * forward + vertical * vertical))
        interval = t - self._setpoint_time
        if interval >= SETPOINT_RATE_MIN_INTERVAL and math.isfinite(interval):
            self._setpoint_rates = (
                (phi_sp - self._setpoints[0]) / interval,
                (theta_sp - self._setpoints[1]) / interval,
            )
        if interval != 0.0:
            self._setpoints = (phi_sp, theta_sp)
            self._setpoint_time = t
        phi_sp_rate, theta_sp_rate = self._setpoint_rates
        # -- thrust with tilt compensation
        cphi, sphi = math.cos(phi), math.sin(phi)
        ctheta = math.cos(theta)
        thrust = mass * fz / max(cphi * ctheta, self._cos_tilt_max)
        # -- rotational PID: angular accelerations [rad/s^2] times nominal inertia
        p, q, r = state.p, state.q, state.r
        q_sin_r_cos = q * sphi + r * cphi
        phi_rate = p + q_sin_r_cos * math.tan(theta)
        theta_rate = q * cphi - r * sphi
        psi_rate = q_sin_r_cos / ctheta
        ephi, etheta, epsi = phi_sp - phi, theta_sp - theta, wrap_angle(ref.psi_ref - psi)
        kp, ki, kd = prm.Kp_r, prm.Ki_r, prm.Kd_r
        tau_x = prm.Ixx_nominal * (kp * ephi + ki * iphi + kd * (phi_sp_rate - phi_rate))
        tau_y = prm.Iyy_nominal * (kp * etheta + ki * itheta + kd * (theta_sp_rate - theta_rate))
        tau_z = prm.Izz_nominal * (kp * epsi + ki * ipsi + kd * (ref.r_ref - psi_rate))
        rotor_x, rotor_y = tau_x, tau_y
        if prm.com_feedforward and com is not None:
            rotor_x, rotor_y = trimmed_torques(tau_x, tau_y, thrust, com.com_x, com.com_y)
        w1, w2, w3, w4, delivered, attitude_scale, yaw_scale = self.allocate(thrust, rotor_x, rotor_y, tau_z)
        # -- integrate the errors over the step, except where a limit holds the channel
        if h > 0.0:
            if not (tilt_limited and ex * ax > 0.0):
                ix += ex * h
            if not (tilt_limited and ey * ay > 0.0):
                iy += ey * h
            if not (delivered < thrust and ez > 0.0 or delivered > thrust and ez < 0.0):
                iz += ez * h
            if not (attitude_scale < 1.0 and ephi * tau_x > 0.0):
                iphi += ephi * h
            if not (attitude_scale < 1.0 and etheta * tau_y > 0.0):
                itheta += etheta * h
            if not (yaw_scale < 1.0 and epsi * tau_z > 0.0):
                ipsi += epsi * h
            self.integrals = [ix, iy, iz, iphi, itheta, ipsi]
        return ControlOutput(
            w1,
            w2,
            w3,
            w4,
            delivered,
            attitude_scale * rotor_x,
            attitude_scale * rotor_y,
            yaw_scale * tau_z,
            phi_sp,
            theta_sp,
        )

    def allocate(self, thrust: float, tau_x: float, tau_y: float, tau_z: float) -> Allocation:
        """Rotor speeds for a wrench [N, N m, body] within [omega_min, omega_max]; priorities: roll/pitch
        torque, then thrust, then yaw torque (each scaled or shifted only as far as the range needs)."""
        lo, hi = self._lo, self._hi
        collective = self.rotors.speeds_squared(thrust, 0.0, 0.0, 0.0)[0]
        b1, b2, b3, b4 = self.rotors.speeds_squared(0.0, tau_x, tau_y, 0.0)
        c1, c2, c3, c4 = self.rotors.speeds_squared(0.0, 0.0, 0.0, tau_z)
        b_low, b_high = min(b1, b2, b3, b4), max(b1, b2, b3, b4)
        attitude_scale = 1.0
        if b_high - b_low > hi - lo:
            attitude_scale = (hi - lo) / (b_high - b_low)
            b1, b2, b3, b4 = (
                b1 * attitude_scale,
                b2 * attitude_scale,
                b3 * attitude_scale,
                b4 * attitude_scale,
            )
            b_low, b_high = b_low * attitude_scale, b_high * attitude_scale
        delivered = min(max(collective, lo - b_low), hi - b_high)
        yaw_scale = 1.0
        for base, c in (
            (delivered + b1, c1),
            (delivered + b2, c2),
            (delivered + b3, c3),
            (delivered + b4, c4),
        ):
            if c > 0.0 and base + c * yaw_scale > hi:
                yaw_scale = (hi - base) / c
            elif c < 0.0 and base + c * yaw_scale < lo:
                yaw_scale = (lo - base) / c
        yaw_scale = max(yaw_scale, 0.0)
        return Allocation(
            math.sqrt(max(delivered + b1 + yaw_scale * c1, 0.0)),
            math.sqrt(max(delivered + b2 + yaw_scale * c2, 0.0)),
            math.sqrt(max(delivered + b3 + yaw_scale * c3, 0.0)),
            math.sqrt(max(delivered + b4 + yaw_scale * c4, 0.0)),
            thrust if delivered == collective else 4.0 * self.params.k_lift * delivered,
            attitude_scale,
            yaw_scale,
        )
