"""A Plant that drops the products of inertia (a diagonal tensor): the torque-free test must fail."""

from vtol_fmus import vtol_plant


class Plant(vtol_plant.Plant):
    def do_step(self, current_time: float, step_size: float) -> bool:
        self.Ixy = self.Ixz = self.Iyz = 0.0
        return super().do_step(current_time, step_size)
