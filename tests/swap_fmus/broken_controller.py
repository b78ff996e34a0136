"""A Controller with a fifth of Eq. 22's translational damping: the altitude-step test must fail."""

import dataclasses

from vtol_fmus import vtol_controller


class Controller(vtol_controller.Controller):
    def make_core(self):
        core = super().make_core()
        return type(core)(dataclasses.replace(core.params, Kd_t=core.params.Kd_t / 5))
