"""Collision toy: same module name as twins/module_b/interop_twin.py, different class."""

from vtol_fmi import VtolSlave, real


class TwinA(VtolSlave):
    DESCRIPTION = "Collision toy A: y = 1"
    VARIABLES = (real("y", "output", "1", "constant 1", 1.0),)

    def do_step(self, current_time: float, step_size: float) -> bool:
        return True
