"""A Wind twice as strong as MIL-F-8785C: the sigma tests must fail."""

from vtol_fmus import vtol_wind


class Wind(vtol_wind.Wind):
    def _copy_outputs(self) -> None:
        super()._copy_outputs()
        self.wind_x, self.wind_y, self.wind_z = 2 * self.wind_x, 2 * self.wind_y, 2 * self.wind_z
