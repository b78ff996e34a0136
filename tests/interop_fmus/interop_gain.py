"""Toy gain FMU for the interoperability tests: y = sign * k * u + bias, held over each step.

Its parameters cover the three SSP parameter types (Real `k`, Boolean `negate`, Integer `bias`)
and its outputs a Real and a Boolean connector.
"""

from __future__ import annotations

from vtol_fmi import Var, VtolSlave, real


class InteropGain(VtolSlave):
    DESCRIPTION = "Toy gain (interoperability tests)"
    STOP_TIME = 10.0
    STEP_SIZE = 0.01
    VARIABLES = (
        real("k", "parameter", "1/s", "gain", 1.0),
        Var("negate", "parameter", "1", "multiply the output by -1", False),
        Var("bias", "parameter", "1", "integer added to the output, in m/s", 0),
        real("u", "input", "m", "input along the toy axis"),
        real("y", "output", "m/s", "sign*k*u + bias, u sampled at the start of the step"),
        Var("positive", "output", "1", "y > 0", False),
    )

    def exit_initialization_mode(self) -> None:
        self._update()

    def do_step(self, current_time: float, step_size: float) -> bool:
        self._update()
        return True

    def _update(self) -> None:
        self.y = (-1.0 if self.negate else 1.0) * self.k * self.u + self.bias
        self.positive = self.y > 0.0
