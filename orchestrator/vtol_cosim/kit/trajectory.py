"""The Trajectory's kit: the published path (Section II, Fig. 5) from its stated geometry.

Vertical take-off from the origin to 10 m by 20 s, then a climb to a circle of radius 30 m at
30 m about the take-off point, on it from 180 s, counter-clockwise seen from above, one lap in
120 s, heading along the path; the velocity outputs are the positions' rates (central
differences of the outputs, independent of how the FMU computes them).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from vtol_cosim.kit.harness import Candidate, Member, fly
from vtol_cosim.kit.report import Check

STEP, STOP = 0.1, 300.0


def published_path(candidate: Candidate, ours: dict[str, Path]) -> list[Check]:
    """The reference from 0 to 300 s against the path's stated geometry."""
    path = fly([Member("Trajectory", candidate.replacement.fmu)], [], STOP, STEP, candidate)
    t = path.time
    x, y, z = path["Trajectory.x_ref"], path["Trajectory.y_ref"], path["Trajectory.z_ref"]
    takeoff, circle = t <= 20.0 + 1e-9, t >= 180.0 - 1e-9
    at = {s: int(np.argmin(np.abs(t - s))) for s in (0.0, 20.0)}
    found = [
        Check(
            "take-off is vertical: horizontal offset until 20 s",
            float(np.max(np.hypot(x, y)[takeoff])),
            1e-6,
            "m",
            "vertical take-off from the origin",
        ),
        Check(
            "take-off altitude: |z_ref(0)| + |z_ref(20 s) - 10 m|",
            float(abs(z[at[0.0]]) + abs(z[at[20.0]] - 10.0)),
            1e-6,
            "m",
            "10 m reached at 20 s",
        ),
        Check(
            "circle from 180 s: radius error",
            float(np.max(np.abs(np.hypot(x, y)[circle] - 30.0))),
            1e-6,
            "m",
            "radius 30 m about the take-off point",
        ),
        Check(
            "circle from 180 s: altitude error",
            float(np.max(np.abs(z[circle] - 30.0))),
            1e-6,
            "m",
            "circle at 30 m",
        ),
    ]
    angle = np.unwrap(np.arctan2(y[circle], x[circle]))
    rate = np.diff(angle) / STEP
    found.append(
        Check(
            "circle: angular rate error (counter-clockwise, 120 s a lap)",
            float(np.max(np.abs(rate - 2 * math.pi / 120.0))),
            1e-6,
            "rad/s",
            "2 pi / 120 s, positive",
        )
    )
    worst = 0.0
    for axis in "xyz":
        position, velocity = path[f"Trajectory.{axis}_ref"], path[f"Trajectory.v{axis}_ref"]
        worst = max(worst, float(np.max(np.abs(np.gradient(position, t)[1:-1] - velocity[1:-1]))))
    found.append(
        Check(
            "velocity outputs are the positions' rates", worst, 2e-3, "m/s", "central differences, h = 0.1 s"
        )
    )
    heading = np.arctan2(path["Trajectory.vy_ref"][circle], path["Trajectory.vx_ref"][circle])
    wrapped = np.angle(np.exp(1j * (path["Trajectory.psi_ref"][circle] - heading)))
    found.append(
        Check(
            "heading along the path on the circle",
            float(np.max(np.abs(wrapped))),
            1e-6,
            "rad",
            "psi_ref = direction of the velocity",
        )
    )
    return found


BENCHES = (published_path,)
