"""How a run couples its FMUs beyond the algorithm's name: input extrapolation and step control."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from vtol_cosim.errors import ConfigurationError
from vtol_cosim.master.extrapolation import ExtrapolationSettings

ADAPTIVE = "adaptive"
MAX_STEP_FACTOR = 5.0  # default max step: five times the run's step (order 1 loses the flight from 60 ms)
MIN_STEP_FACTOR = 0.1  # default min step: a tenth of it


DEFAULT_TOLERANCE = 1e-4
# what the adaptive algorithm extrapolates with when told nothing: at order 0 its estimate is the
# hold's O(h) miss, which a ramp (the take-off's reference) keeps over any tolerance at every step;
# lead 0.75 on every input halves the Controller-Plant loop's 1.5-step delay on each side
ADAPTIVE_EXTRAPOLATION = ExtrapolationSettings(order=1, lead=0.75)
STEP_CONTROL_OPTIONS = (("tolerance", "--tolerance"), ("max_step", "--max-step"), ("min_step", "--min-step"))


@dataclass(frozen=True)
class StepControl:
    """The adaptive algorithm's tolerance and step bounds [s]; None: not given (the default
    tolerance, bounds from the run's step), so that a run of another algorithm can refuse them."""

    tolerance: float | None = None  # of each coupled input's one-step miss, in its own scale
    max_step: float | None = None
    min_step: float | None = None

    def given(self) -> list[str]:
        """The options of the fields set, as the command line names them."""
        return [option for name, option in STEP_CONTROL_OPTIONS if getattr(self, name) is not None]

    def check(self) -> None:
        if self.tolerance is not None and not (math.isfinite(self.tolerance) and self.tolerance > 0):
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
        """Checked, with the min and max step [s] as given or from the run's step: a tenth and five times."""
        self.check()
        max_step = self.max_step if self.max_step is not None else MAX_STEP_FACTOR * step
        min_step = self.min_step if self.min_step is not None else min(MIN_STEP_FACTOR * step, max_step)
        if min_step > max_step:
            raise ConfigurationError(
                f"min step {min_step:g} s is above the max step {max_step:g} s",
                element="coupling.step_control.min_step",
            )
        tolerance = self.tolerance if self.tolerance is not None else DEFAULT_TOLERANCE
        return StepControl(tolerance, max_step, min_step)


@dataclass(frozen=True)
class CouplingSettings:
    """Input extrapolation (jacobi and adaptive) and step control (adaptive only)."""

    extrapolation: ExtrapolationSettings = field(default_factory=ExtrapolationSettings)
    step_control: StepControl = field(default_factory=StepControl)

    def for_run(self, algorithm: str, step: float) -> CouplingSettings:
        """These settings, checked for `algorithm`, with the step bounds made explicit for a run whose
        step is `step` [s]. Step control given to an algorithm without it is refused, not ignored;
        adaptive with the default (no) extrapolation extrapolates with ADAPTIVE_EXTRAPOLATION."""
        given = self.step_control.given()
        if given and algorithm != ADAPTIVE:
            raise ConfigurationError(
                f"applies to --algorithm {ADAPTIVE} only, not to {algorithm} (which steps at --step)",
                element=given[0],
            )
        extrapolation = self.extrapolation
        if algorithm == ADAPTIVE and extrapolation == ExtrapolationSettings():
            extrapolation = ADAPTIVE_EXTRAPOLATION
        extrapolation.check()
        return CouplingSettings(extrapolation, self.step_control.bounded(step))
