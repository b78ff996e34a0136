"""The Plant core: 6-DOF rigid airframe with in-flight mass, inertia and centre-of-mass changes.

Translation (Eq. 7, CoM):   m (xi_dd + g i_z) = R [0 0 T]^T + R F_drag
Rotation (Newton-Euler):    I nu_dot + nu x (I nu) = tau_rotors + M_drag        (full symmetric I)
Attitude:                   unit quaternion, q_dot = q (x) (0, nu) / 2; ZYX Euler angles are outputs
Wind drag (Eq. 20, body):   F_i = c rho S_i W_i |W_i| / 2,  M_i = l F_i    (i = body x, y, z)

`mass`, `inertia` (matrix entries as printed in Eq. 21, about the current CoM, body axes) and the
CoM offset are inputs held over each step. A separation with zero relative velocity leaves the
velocity of the airframe and its body rates continuous; only the force and moment balance changes.
Outputs refer to the rotor-cross centre, a point fixed in the airframe (it is the CoM while the
offset is zero), so a CoM shift does not make the position jump.

Ground: z = 0 is a unilateral contact. Resting on its gear, the airframe is held still while the
net vertical force presses it down and lifts off when it points up; a touch-down is perfectly
plastic (no sinking, no bounce). Fixed RK4 sub-steps of at most `max_substep` inside `step`.

The derivative runs in plain floats (four calls per sub-step): numpy on 3-vectors would cost more
than the arithmetic.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, fields

from .frames import euler_from_quaternion, quaternion_from_euler, unwrap_angle
from .rotors import RotorLayout

Vector3 = tuple[float, float, float]
InertiaEntries = tuple[float, float, float, float, float, float]  # Ixx, Iyy, Izz, Ixy, Ixz, Iyz
STANDARD_GRAVITY = 9.80665
MIN_SUBSTEP = 1e-6  # s: shorter RK4 sub-steps would make one 10 ms step take 10^4 of them and more


@dataclass(frozen=True)
class AirframeParameters:
    """Constants and initial state of the airframe; the defaults are the Plant FMU's (docs/plant.md)."""

    k_lift: float = 1.2  # N s^2/rad^2, rotor thrust k omega^2 (Table 1)
    k_drag: float = 0.083  # N m s^2/rad^2, rotor reaction torque h omega^2 (Table 1)
    arm_length: float = 0.5  # m, rotor hub to rotor-cross centre (Table 1, l_m)
    g: float = STANDARD_GRAVITY  # m/s^2
    drag_coeff: float = 1.0  # -, c of Eq. 20 (bluff airframe, flat-plate-like)
    air_density: float = 1.225  # kg/m^3, rho of Eq. 20 (ISA sea level)
    area_x: float = 0.2  # m^2, S_x: frontal area, normal to body x
    area_y: float = 0.6  # m^2, S_y: side area, normal to body y
    area_z: float = 1.8  # m^2, S_z: planform area, normal to body z
    drag_arm: float = 0.1  # m, l of Eq. 20: centre-of-pressure offset (docs/plant.md)
    wind_drag_relative: bool = False  # False: W = wind (Eq. 20 as published); True: W = wind - velocity
    max_substep: float = 0.01  # s, longest RK4 sub-step
    x0: float = 0.0
    y0: float = 0.0
    z0: float = 0.0
    phi0: float = 0.0
    theta0: float = 0.0
    psi0: float = 0.0
    vx0: float = 0.0
    vy0: float = 0.0
    vz0: float = 0.0
    p0: float = 0.0
    q0: float = 0.0
    r0: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name != "wind_drag_relative" and not math.isfinite(value):
                raise ValueError(f"airframe parameter {f.name} must be finite, got {value!r}")
        for name in ("k_lift", "arm_length"):
            if getattr(self, name) <= 0.0:
                raise ValueError(f"airframe parameter {name} must be > 0, got {getattr(self, name)!r}")
        if not self.max_substep >= MIN_SUBSTEP:
            raise ValueError(
                f"airframe parameter max_substep must be >= {MIN_SUBSTEP:g} s, got {self.max_substep!r}"
            )
        for name in (
            "k_drag",
            "g",
            "drag_coeff",
            "air_density",
            "area_x",
            "area_y",
            "area_z",
            "drag_arm",
            "z0",
        ):
            if getattr(self, name) < 0.0:
                raise ValueError(f"airframe parameter {name} must be >= 0, got {getattr(self, name)!r}")


@dataclass(frozen=True, slots=True)
class AirframeState:
    """Kinematic state at the end of a step: rotor-cross centre, SI units.

    x, y, z, vx, vy, vz: inertial (z up); phi, theta, psi: ZYX Euler angles of Eq. 1, psi
    continuous (unwrapped); p, q, r: body rates; speed: |inertial velocity|.
    """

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
    speed: float
    on_ground: bool


@dataclass(frozen=True)
class Accelerations:
    """Linear acceleration of the CoM [m/s^2, inertial] and angular acceleration [rad/s^2, body]."""

    ax: float
    ay: float
    az: float
    p_dot: float
    q_dot: float
    r_dot: float


def principal_moments(inertia: InertiaEntries) -> tuple[float, float, float]:
    """Eigenvalues of the symmetric inertia matrix, ascending (closed form, plain floats)."""
    ixx, iyy, izz, ixy, ixz, iyz = inertia
    off = ixy * ixy + ixz * ixz + iyz * iyz
    mean = (ixx + iyy + izz) / 3.0
    if off == 0.0:
        return tuple(sorted((ixx, iyy, izz)))  # type: ignore[return-value]
    a, b, c = ixx - mean, iyy - mean, izz - mean
    spread = math.sqrt((a * a + b * b + c * c + 2.0 * off) / 6.0)
    det = a * (b * c - iyz * iyz) - ixy * (ixy * c - iyz * ixz) + ixz * (ixy * iyz - b * ixz)
    half_cos = max(-1.0, min(1.0, det / (2.0 * spread**3)))
    angle = math.acos(half_cos) / 3.0
    largest = mean + 2.0 * spread * math.cos(angle)
    smallest = mean + 2.0 * spread * math.cos(angle + 2.0 * math.pi / 3.0)
    return smallest, 3.0 * mean - largest - smallest, largest


def check_inertia(inertia: InertiaEntries) -> None:
    """Raise ValueError unless the entries form a physical inertia matrix.

    Positive definite, and each principal moment at most the sum of the other two (the triangle
    inequality every real mass distribution satisfies), to a relative 1e-9.
    """
    if len(inertia) != 6 or not all(math.isfinite(v) for v in inertia):
        raise ValueError(f"inertia (Ixx, Iyy, Izz, Ixy, Ixz, Iyz) must be 6 finite numbers, got {inertia!r}")
    small, middle, large = principal_moments(inertia)
    tolerance = 1e-9 * (small + middle + large)
    if small <= 0.0:
        raise ValueError(f"inertia {inertia!r} is not positive definite (principal moment {small:.6g})")
    if large > small + middle + tolerance:
        raise ValueError(
            f"inertia {inertia!r} is not physical: principal moment {large:.6g} exceeds "
            f"the sum of the other two ({small + middle:.6g})"
        )


def inverse_inertia(inertia: InertiaEntries) -> InertiaEntries:
    """Entries (same order as the input) of the inverse of the symmetric inertia matrix."""
    ixx, iyy, izz, ixy, ixz, iyz = inertia
    c11 = iyy * izz - iyz * iyz
    c22 = ixx * izz - ixz * ixz
    c33 = ixx * iyy - ixy * ixy
    c12 = ixz * iyz - ixy * izz
    c13 = ixy * iyz - ixz * iyy
    c23 = ixy * ixz - ixx * iyz
    inv_det = 1.0 / (ixx * c11 + ixy * c12 + ixz * c13)
    return (c11 * inv_det, c22 * inv_det, c33 * inv_det, c12 * inv_det, c13 * inv_det, c23 * inv_det)


class Airframe:
    """The airframe's state and its integration over communication steps of any length."""

    def __init__(self, params: AirframeParameters = AirframeParameters()) -> None:
        self.params = params
        self.rotors = RotorLayout(params.arm_length, params.k_lift, params.k_drag)
        half_rho_c = 0.5 * params.air_density * params.drag_coeff
        self._drag = (half_rho_c * params.area_x, half_rho_c * params.area_y, half_rho_c * params.area_z)
        # CoM state (inertial position and velocity), attitude quaternion, body rates
        self._pos = [params.x0, params.y0, params.z0]
        self._vel = [params.vx0, params.vy0, params.vz0]
        self._quat = list(quaternion_from_euler(params.phi0, params.theta0, params.psi0))
        self._rates = [params.p0, params.q0, params.r0]
        self._com: Vector3 = (0.0, 0.0, 0.0)
        self._inertia: InertiaEntries | None = None
        self._inverse: InertiaEntries = (0.0,) * 6
        self._on_ground = params.z0 <= 0.0 and params.vz0 <= 0.0
        self._psi = params.psi0
        self._state = AirframeState(
            params.x0,
            params.y0,
            params.z0,
            params.vx0,
            params.vy0,
            params.vz0,
            params.phi0,
            params.theta0,
            params.psi0,
            params.p0,
            params.q0,
            params.r0,
            math.sqrt(params.vx0**2 + params.vy0**2 + params.vz0**2),
            self._on_ground,
        )

    @property
    def state(self) -> AirframeState:
        """The state at the end of the last step (the initial state before the first)."""
        return self._state

    @property
    def quaternion(self) -> tuple[float, float, float, float]:
        """Attitude as a unit quaternion (w, x, y, z), body to inertial."""
        return tuple(self._quat)  # type: ignore[return-value]

    def step(
        self,
        h: float,
        *,
        omega: tuple[float, float, float, float],
        mass: float,
        inertia: InertiaEntries,
        wind: Vector3 = (0.0, 0.0, 0.0),
        com: Vector3 = (0.0, 0.0, 0.0),
    ) -> AirframeState:
        """Advance by h seconds with the inputs held constant, and return the new state.

        omega: rotor speeds 1..4 [rad/s] (rotors.py); mass [kg]; inertia: tuple (Ixx, Iyy, Izz, Ixy,
        Ixz, Iyz) [kg m^2] about the current CoM, body axes; wind: wind velocity [m/s], inertial;
        com: CoM position relative to the rotor-cross centre [m], body axes.
        """
        if not (h > 0.0 and math.isfinite(h)):
            raise ValueError(f"step size must be finite and > 0, got {h!r}")
        derivative = self._apply_inputs(omega, mass, inertia, wind, com)
        substeps = max(1, math.ceil(h / self.params.max_substep - 1e-9))
        self._integrate(derivative, h / substeps, substeps)
        self._state = self._output_state()
        return self._state

    def accelerations(
        self,
        *,
        omega: tuple[float, float, float, float],
        mass: float,
        inertia: InertiaEntries,
        wind: Vector3 = (0.0, 0.0, 0.0),
        com: Vector3 = (0.0, 0.0, 0.0),
    ) -> Accelerations:
        """The equations of motion evaluated at the current state, in free flight (no ground)."""
        derivative = self._apply_inputs(omega, mass, inertia, wind, com)
        ax, ay, az, _, _, _, _, p_dot, q_dot, r_dot = derivative(*self._vel, *self._quat, *self._rates)
        return Accelerations(ax, ay, az, p_dot, q_dot, r_dot)

    def equations_of_motion(
        self,
        *,
        omega: tuple[float, float, float, float],
        mass: float,
        inertia: InertiaEntries,
        wind: Vector3 = (0.0, 0.0, 0.0),
    ) -> Callable[..., tuple[float, ...]]:
        """The free-flight right-hand side with these inputs held and the CoM at the rotor-cross centre:
        (v, quaternion, nu) -> (CoM acceleration, quaternion rate, nu_dot), as `step` integrates it.
        For a solver that owns the state (vtol_cosim's monolithic reference)."""
        return self._apply_inputs(omega, mass, inertia, wind, (0.0, 0.0, 0.0))

    # -- internals ------------------------------------------------------------------------------
    def _rotate(self, bx: float, by: float, bz: float) -> Vector3:
        """Body components -> inertial components with the current attitude."""
        w, x, y, z = self._quat
        return (
            (1.0 - 2.0 * (y * y + z * z)) * bx + 2.0 * (x * y - w * z) * by + 2.0 * (x * z + w * y) * bz,
            2.0 * (x * y + w * z) * bx + (1.0 - 2.0 * (x * x + z * z)) * by + 2.0 * (y * z - w * x) * bz,
            2.0 * (x * z - w * y) * bx + 2.0 * (y * z + w * x) * by + (1.0 - 2.0 * (x * x + y * y)) * bz,
        )

    def _reference_offsets(self) -> tuple[Vector3, Vector3]:
        """Inertial position and velocity of the CoM relative to the rotor-cross centre."""
        cx, cy, cz = self._com
        p, q, r = self._rates
        return self._rotate(cx, cy, cz), self._rotate(q * cz - r * cy, r * cx - p * cz, p * cy - q * cx)

    def _move_com(self, com: Vector3) -> None:
        """A new CoM offset (a store left with zero relative velocity): the airframe does not move."""
        (dx, dy, dz), (ux, uy, uz) = self._reference_offsets()
        ref_pos = (self._pos[0] - dx, self._pos[1] - dy, self._pos[2] - dz)
        ref_vel = (self._vel[0] - ux, self._vel[1] - uy, self._vel[2] - uz)
        if not all(math.isfinite(c) for c in com):
            raise ValueError(f"centre-of-mass offset must be finite, got {com!r}")
        self._com = tuple(com)  # type: ignore[assignment]
        (dx, dy, dz), (ux, uy, uz) = self._reference_offsets()
        self._pos = [ref_pos[0] + dx, ref_pos[1] + dy, ref_pos[2] + dz]
        self._vel = [ref_vel[0] + ux, ref_vel[1] + uy, ref_vel[2] + uz]

    def _output_state(self) -> AirframeState:
        if self._com == (0.0, 0.0, 0.0):
            dx = dy = dz = 0.0
            vx, vy, vz = self._vel
        else:
            (dx, dy, dz), (ux, uy, uz) = self._reference_offsets()
            vx, vy, vz = self._vel[0] - ux, self._vel[1] - uy, self._vel[2] - uz
        phi, theta, psi = euler_from_quaternion(*self._quat)
        self._psi = psi = unwrap_angle(psi, self._psi)
        p, q, r = self._rates
        return AirframeState(
            self._pos[0] - dx,
            self._pos[1] - dy,
            max(0.0, self._pos[2] - dz),
            vx,
            vy,
            vz,
            phi,
            theta,
            psi,
            p,
            q,
            r,
            math.sqrt(vx * vx + vy * vy + vz * vz),
            self._on_ground,
        )

    def _apply_inputs(
        self,
        omega: tuple[float, float, float, float],
        mass: float,
        inertia: InertiaEntries,
        wind: Vector3,
        com: Vector3,
    ) -> Callable[..., tuple[float, ...]]:
        """Check and take the inputs; return the right-hand side they hold constant:
        (v, quaternion, nu) -> (xi_dd of the CoM, quaternion rate, nu_dot)."""
        if not (mass > 0.0 and math.isfinite(mass)):
            raise ValueError(f"mass must be finite and > 0 kg, got {mass!r}")
        if inertia != self._inertia:
            check_inertia(inertia)
            self._inertia = tuple(inertia)  # type: ignore[assignment]
            self._inverse = inverse_inertia(self._inertia)
        w1, w2, w3, w4 = omega
        wx, wy, wz = wind
        if not math.isfinite(w1 + w2 + w3 + w4 + wx + wy + wz):
            name = next(
                n
                for n, v in zip(
                    ("omega1", "omega2", "omega3", "omega4", "wind_x", "wind_y", "wind_z"),
                    (w1, w2, w3, w4, wx, wy, wz),
                )
                if not math.isfinite(v)
            )
            raise ValueError(f"input {name} must be finite")
        if com != self._com:
            self._move_com(com)
        thrust, tau_x, tau_y, tau_z = self.rotors.wrench(w1, w2, w3, w4)
        cx, cy, _ = self._com
        # the rotors push at the rotor-cross centre: their moment about the CoM
        tau_x -= cy * thrust
        tau_y += cx * thrust
        g = self.params.g
        relative = self.params.wind_drag_relative
        arm = self.params.drag_arm
        kx, ky, kz = self._drag
        jxx, jyy, jzz, jxy, jxz, jyz = self._inertia  # type: ignore[misc]
        i11, i22, i33, i12, i13, i23 = self._inverse
        inv_m = 1.0 / mass

        def derivative(
            vx: float,
            vy: float,
            vz: float,
            a: float,
            b: float,
            c: float,
            d: float,
            p: float,
            q: float,
            r: float,
        ) -> tuple[float, ...]:
            r11 = 1.0 - 2.0 * (c * c + d * d)
            r12 = 2.0 * (b * c - a * d)
            r13 = 2.0 * (b * d + a * c)
            r21 = 2.0 * (b * c + a * d)
            r22 = 1.0 - 2.0 * (b * b + d * d)
            r23 = 2.0 * (c * d - a * b)
            r31 = 2.0 * (b * d - a * c)
            r32 = 2.0 * (c * d + a * b)
            r33 = 1.0 - 2.0 * (b * b + c * c)
            if relative:
                ux, uy, uz = wx - vx, wy - vy, wz - vz
            else:
                ux, uy, uz = wx, wy, wz
            wbx = r11 * ux + r21 * uy + r31 * uz
            wby = r12 * ux + r22 * uy + r32 * uz
            wbz = r13 * ux + r23 * uy + r33 * uz
            fx = kx * wbx * abs(wbx)
            fy = ky * wby * abs(wby)
            fz = kz * wbz * abs(wbz)
            mx = tau_x + arm * fx
            my = tau_y + arm * fy
            mz = tau_z + arm * fz
            fz += thrust
            hx = jxx * p + jxy * q + jxz * r
            hy = jxy * p + jyy * q + jyz * r
            hz = jxz * p + jyz * q + jzz * r
            ex = mx - (q * hz - r * hy)
            ey = my - (r * hx - p * hz)
            ez = mz - (p * hy - q * hx)
            return (
                (r11 * fx + r12 * fy + r13 * fz) * inv_m,
                (r21 * fx + r22 * fy + r23 * fz) * inv_m,
                (r31 * fx + r32 * fy + r33 * fz) * inv_m - g,
                -0.5 * (b * p + c * q + d * r),
                0.5 * (a * p + c * r - d * q),
                0.5 * (a * q - b * r + d * p),
                0.5 * (a * r + b * q - c * p),
                i11 * ex + i12 * ey + i13 * ez,
                i12 * ex + i22 * ey + i23 * ez,
                i13 * ex + i23 * ey + i33 * ez,
            )

        return derivative

    def _integrate(self, derivative: Callable[..., tuple[float, ...]], dt: float, substeps: int) -> None:
        """`substeps` RK4 steps of dt with the ground contact checked between them."""
        cx, cy, cz = self._com
        x, y, z = self._pos
        vx, vy, vz = self._vel
        a, b, c, d = self._quat
        p, q, r = self._rates
        half = 0.5 * dt
        sixth = dt / 6.0
        for _ in range(substeps):
            if self._on_ground:
                if derivative(0.0, 0.0, 0.0, a, b, c, d, 0.0, 0.0, 0.0)[2] <= 0.0:
                    vx = vy = vz = p = q = r = 0.0
                    continue
                self._on_ground = False
            k1 = derivative(vx, vy, vz, a, b, c, d, p, q, r)
            v2 = (vx + half * k1[0], vy + half * k1[1], vz + half * k1[2])
            k2 = derivative(
                *v2,
                a + half * k1[3],
                b + half * k1[4],
                c + half * k1[5],
                d + half * k1[6],
                p + half * k1[7],
                q + half * k1[8],
                r + half * k1[9],
            )
            v3 = (vx + half * k2[0], vy + half * k2[1], vz + half * k2[2])
            k3 = derivative(
                *v3,
                a + half * k2[3],
                b + half * k2[4],
                c + half * k2[5],
                d + half * k2[6],
                p + half * k2[7],
                q + half * k2[8],
                r + half * k2[9],
            )
            v4 = (vx + dt * k3[0], vy + dt * k3[1], vz + dt * k3[2])
            k4 = derivative(
                *v4,
                a + dt * k3[3],
                b + dt * k3[4],
                c + dt * k3[5],
                d + dt * k3[6],
                p + dt * k3[7],
                q + dt * k3[8],
                r + dt * k3[9],
            )
            x += sixth * (vx + 2.0 * (v2[0] + v3[0]) + v4[0])
            y += sixth * (vy + 2.0 * (v2[1] + v3[1]) + v4[1])
            z += sixth * (vz + 2.0 * (v2[2] + v3[2]) + v4[2])
            vx += sixth * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0])
            vy += sixth * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1])
            vz += sixth * (k1[2] + 2.0 * (k2[2] + k3[2]) + k4[2])
            a += sixth * (k1[3] + 2.0 * (k2[3] + k3[3]) + k4[3])
            b += sixth * (k1[4] + 2.0 * (k2[4] + k3[4]) + k4[4])
            c += sixth * (k1[5] + 2.0 * (k2[5] + k3[5]) + k4[5])
            d += sixth * (k1[6] + 2.0 * (k2[6] + k3[6]) + k4[6])
            p += sixth * (k1[7] + 2.0 * (k2[7] + k3[7]) + k4[7])
            q += sixth * (k1[8] + 2.0 * (k2[8] + k3[8]) + k4[8])
            r += sixth * (k1[9] + 2.0 * (k2[9] + k3[9]) + k4[9])
            norm = 1.0 / math.sqrt(a * a + b * b + c * c + d * d)
            a, b, c, d = a * norm, b * norm, c * norm, d * norm
            # touch-down: the rotor-cross centre below z = 0 is put back on the ground, at rest
            height = z - (
                2.0 * (b * d - a * c) * cx + 2.0 * (c * d + a * b) * cy + (1.0 - 2.0 * (b * b + c * c)) * cz
            )
            if height < 0.0:
                z -= height
                vx = vy = vz = p = q = r = 0.0
                self._on_ground = True
        self._pos = [x, y, z]
        self._vel = [vx, vy, vz]
        self._quat = [a, b, c, d]
        self._rates = [p, q, r]
