"""Toy Plant-like FMU for the interoperability tests: an undamped harmonic oscillator.

x'' = -omega^2 x, advanced with its exact discrete solution, so every master that calls it at
t0 + n*h must reproduce x0*cos(omega*t) to rounding, whatever its step.
"""

from __future__ import annotations

import math
import threading

from vtol_fmi import Var, VtolSlave, real


class InteropOscillator(VtolSlave):
    DESCRIPTION = "Toy harmonic oscillator (interoperability tests)"
    STOP_TIME = 10.0
    STEP_SIZE = 0.01
    VARIABLES = (
        real("omega", "parameter", "rad/s", "angular frequency", 1.0),
        real("x0", "parameter", "m", "initial position along the toy axis", 1.0),
        real("x", "output", "m", "position along the toy axis"),
        real("v", "output", "m/s", "velocity along the toy axis"),
        Var("thread_id", "output", "1", "native id of the thread that ran the last FMI call", 0),
    )

    def exit_initialization_mode(self) -> None:
        self.x, self.v = self.x0, 0.0
        self.thread_id = threading.get_native_id()

    def do_step(self, current_time: float, step_size: float) -> bool:
        c, s = math.cos(self.omega * step_size), math.sin(self.omega * step_size)
        self.x, self.v = c * self.x + s * self.v / self.omega, -self.omega * s * self.x + c * self.v
        self.thread_id = threading.get_native_id()
        return True
