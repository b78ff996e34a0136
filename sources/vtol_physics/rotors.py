"""The four lift rotors in the cross (X) arrangement of Fig. 2, and their mixing.

Body axes: x forward, y left, z up (the body frame that Eq. 1 rotates into the z-up inertial frame).
Rotor i sits at azimuth AZIMUTHS[i] from +x towards +y (counter-clockwise seen from above), at
`arm_length` from the centre of mass:

    rotor 1: front-right (-45 deg), spins counter-clockwise seen from above
    rotor 2: front-left  (+45 deg), spins clockwise
    rotor 3: rear-left  (+135 deg), spins counter-clockwise
    rotor 4: rear-right (-135 deg), spins clockwise

Each rotor gives thrust k_lift * omega^2 along body +z and a reaction torque k_drag * omega^2 about
body z opposite to its spin (Table 1: k = 1.2, h = 0.083). Plain floats, not numpy: these run
every integration sub-step, where numpy's per-call overhead on 4-vectors would dominate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

AZIMUTHS_DEG = (-45.0, 45.0, 135.0, -135.0)
SPIN_CCW = (1, -1, 1, -1)  # +1: counter-clockwise seen from above (positive about +z)


@dataclass(frozen=True)
class RotorLayout:
    """Geometry and constants of the four rotors (Table 1)."""

    arm_length: float = 0.5  # m, rotor hub to centre of mass
    k_lift: float = 1.2  # N s^2/rad^2, thrust = k_lift * omega^2
    k_drag: float = 0.083  # N m s^2/rad^2, reaction torque = k_drag * omega^2

    @property
    def half_span(self) -> float:
        """Distance of each rotor from the body x and y axes: arm_length / sqrt(2)."""
        return self.arm_length / math.sqrt(2.0)

    def positions(self) -> tuple[tuple[float, float], ...]:
        """(x, y) of each rotor hub in body axes, metres."""
        return tuple(
            (self.arm_length * math.cos(math.radians(a)), self.arm_length * math.sin(math.radians(a)))
            for a in AZIMUTHS_DEG
        )

    def wrench(self, w1: float, w2: float, w3: float, w4: float) -> tuple[float, float, float, float]:
        """Total thrust [N] and body torques tau_x, tau_y, tau_z [N m] for rotor speeds [rad/s]."""
        k, d = self.k_lift, self.half_span
        t1, t2, t3, t4 = k * w1 * w1, k * w2 * w2, k * w3 * w3, k * w4 * w4
        thrust = t1 + t2 + t3 + t4
        tau_x = d * (-t1 + t2 + t3 - t4)
        tau_y = d * (-t1 - t2 + t3 + t4)
        tau_z = self.k_drag * (-w1 * w1 + w2 * w2 - w3 * w3 + w4 * w4)
        return thrust, tau_x, tau_y, tau_z

    def speeds_squared(
        self, thrust: float, tau_x: float, tau_y: float, tau_z: float
    ) -> tuple[float, float, float, float]:
        """omega_i^2 that give exactly this thrust and torque (the inverse of `wrench`).

        Values may come out negative where the demand is infeasible; the caller saturates them.
        """
        k, d = self.k_lift, self.half_span
        a = thrust / k
        b = tau_x / (k * d)
        c = -tau_y / (k * d)
        e = tau_z / self.k_drag
        return ((a - b + c - e) / 4.0, (a + b + c + e) / 4.0, (a + b - c - e) / 4.0, (a - b - c + e) / 4.0)
