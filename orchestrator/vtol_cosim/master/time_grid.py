"""A run's time: start, stop and communication step, checked once, and the event times inside it.

Time is t0 + n*h from an integer step counter, never accumulated; the last step is shortened to end
exactly on the stop. Event times (a release, from the parameters the SSD marks as event times)
that are not grid points become communication points of their own (execution.py splits the step).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from vtol_cosim.errors import ConfigurationError
from vtol_cosim.plan.resolve import Plan

MAX_STEPS = 1e8
Place = dict[str, str]  # ConfigurationError's file and element: where a time came from


@dataclass(frozen=True)
class TimeGrid:
    """Start, stop and communication step [s], checked when made (the one check of a run's times):
    finite, stop after start, step positive and not longer than the run, at most `MAX_STEPS` steps.

    `places` says where each came from, for the messages: "start", "stop", "step" and "steps"
    (what to blame for too many steps) -> ConfigurationError's `file`, `element` (default: the
    argument, `stop` or `step`; the steps blame the step's place)."""

    start: float
    stop: float
    step: float
    places: dict[str, Place] = field(default_factory=dict, compare=False, repr=False)

    def _refuse(self, what: str, message: str) -> ConfigurationError:
        default = self.places.get("step", {"element": "step"}) if what == "steps" else {"element": what}
        return ConfigurationError(message, **self.places.get(what, default))

    def __post_init__(self) -> None:
        start, stop, step = self.start, self.stop, self.step
        for name in ("start", "stop", "step"):
            if not math.isfinite(getattr(self, name)):
                raise self._refuse(name, f"must be finite, not {getattr(self, name)!r}")
        if stop <= start:
            raise self._refuse("stop", f"stop time {stop:g} s must be after the start time {start:g} s")
        if step <= 0:
            raise self._refuse("step", f"step must be positive, not {step:g} s")
        if step > stop - start:
            raise self._refuse("step", f"step {step:g} s is longer than the run ({start:g} s to {stop:g} s)")
        steps = (stop - start) / step
        if steps > MAX_STEPS:
            run = f"{start:g} s to {stop:g} s at a step of {step:g} s"
            raise self._refuse("steps", f"{run} is {steps:.3g} steps, more than {MAX_STEPS:.0e}")

    @property
    def steps(self) -> int:
        """Grid steps; the last one is shortened to end exactly on `stop`."""
        return max(1, math.ceil((self.stop - self.start) / self.step - 1e-9))

    def point(self, n: int) -> float:
        return min(self.start + n * self.step, self.stop)


def event_points(plan: Plan, grid: TimeGrid) -> list[float]:
    """Event times strictly inside the run that are not already grid points, sorted."""
    tolerance = 1e-9 * grid.step
    points: list[float] = []
    for event in plan.events:
        if not grid.start + tolerance < event.time < grid.stop - tolerance:
            continue
        n = round((event.time - grid.start) / grid.step)
        if abs(grid.point(n) - event.time) <= tolerance:
            continue
        if not points or event.time - points[-1] > tolerance:
            points.append(event.time)
    return points
