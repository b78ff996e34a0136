"""Collision toy: same module name as twins/module_a/interop_twin.py, different class."""

from vtol_fmi import VtolSlave, real


class TwinB(VtolSlave):
    DESCRIPTION = "Collision toy B: y = 2"
    VARIABLES = (real("y", "output", "1", "constant 2", 2.0),)

    def do_step(self, current_time: float, step_size: float) -> bool:
        return True
