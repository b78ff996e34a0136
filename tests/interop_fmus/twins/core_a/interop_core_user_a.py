"""Collision toy: a unique module name, but a bundled helper `twin_core` that its twin also bundles."""

import twin_core
from vtol_fmi import VtolSlave, real


class CoreUserA(VtolSlave):
    DESCRIPTION = "Collision toy: y = twin_core.SCALE (1.0 in this FMU's own copy)"
    VARIABLES = (real("y", "output", "1", "twin_core.SCALE as imported by the instance"),)

    def exit_initialization_mode(self) -> None:
        self.y = twin_core.SCALE

    def do_step(self, current_time: float, step_size: float) -> bool:
        return True
