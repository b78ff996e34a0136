"""How a run couples its FMUs beyond the algorithm's name: input extrapolation and step control."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from vtol_cosim.errors import ConfigurationError
from vtol_cosim.master.extrapolation import ExtrapolationSettings

ADAPTIVE = "adaptive"
MAX_STEP_FACTOR = 10.0  # default max step: ten times the run's step
MIN_STEP_FACTOR = 0.1  # default min step: a tenth of it


@dataclass(frozen=True)
class StepControl:
    """The adaptive algorithm's tolerances and step bounds [s] (None: from the run's step)."""

    tolerance: float = 1e-4  # relative, and absolute in the signals' units
    max_step: float | None = None
    min_step: float | None = None

    def check(self) -> None:
        if not (math.isfinite(self.tolerance) and self.tolerance > 0):
            raise ConfigurationError(
                f"tolerance must be positive, not {self.tolerance:g}",
                element="coupling.step_control.tolerance",
            )
        for name in ("max_step", "min_step"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value > 0):
                element = f"coupling.step_control.{name}"
                raise ConfigurationError(f"must be positive, not {value:g} s", element=element)
        if self.max_step is not None and self.min_step is not None and self.min_step > self.max_step:
            raise ConfigurationError(
                f"min step {self.min_step:g} s is above the max step {self.max_step:g} s",
                element="coupling.step_control.min_step",
            )

    def bounded(self, step: float) -> StepControl:
        """Checked, with the min and max step [s] as given or from the run's step: a tenth and ten times."""
        self.check()
        max_step = self.max_step if self.max_step is not None else MAX_STEP_FACTOR * step
        min_step = self.min_step if self.min_step is not None else min(MIN_STEP_FACTOR * step, max_step)
        if min_step > max_step:
            raise ConfigurationError(
                f"min step {min_step:g} s is above the max step {max_step:g} s",
                element="coupling.step_control.min_step",
            )
        return StepControl(self.tolerance, max_step, min_step)


@dataclass(frozen=True)
class CouplingSettings:
    """Input extrapolation (jacobi and adaptive) and step control (adaptive only)."""

    extrapolation: ExtrapolationSettings = field(default_factory=ExtrapolationSettings)
    step_control: StepControl = field(default_factory=StepControl)

    def for_step(self, step: float) -> CouplingSettings:
        """These settings, checked, with the step bounds made explicit for a run whose step is `step` [s]."""
        self.extrapolation.check()
        return CouplingSettings(self.extrapolation, self.step_control.bounded(step))
