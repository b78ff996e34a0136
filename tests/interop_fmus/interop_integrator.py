"""Toy integrator FMU for the interoperability tests: x(t+h) = x(t) + h*u while `enable`.

Exact for an input held constant over the step (zero-order hold), as every master here does.
"""

from __future__ import annotations

from vtol_fmi import Var, VtolSlave, real


class InteropIntegrator(VtolSlave):
    DESCRIPTION = "Toy integrator (interoperability tests)"
    STOP_TIME = 10.0
    STEP_SIZE = 0.01
    VARIABLES = (
        real("x0", "parameter", "m", "initial value of x"),
        real("u", "input", "m/s", "rate of x"),
        Var("enable", "input", "1", "integrate only while true", True),
        real("x", "output", "m", "integral of u over the enabled steps, from x0"),
    )

    def exit_initialization_mode(self) -> None:
        self.x = self.x0

    def do_step(self, current_time: float, step_size: float) -> bool:
        if self.enable:
            self.x += step_size * self.u
        return True
