"""A Trajectory whose circle is 10 % too small: the radius test must fail."""

from vtol_fmus import vtol_trajectory


class Trajectory(vtol_trajectory.Trajectory):
    def _publish(self, ref) -> None:
        super()._publish(ref)
        self.x_ref, self.y_ref = 0.9 * self.x_ref, 0.9 * self.y_ref
