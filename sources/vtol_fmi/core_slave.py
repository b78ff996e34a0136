"""`CoreModel`: an `FmuModel` around one physics core, built when initialisation ends.

Trajectory, Controller and PayloadRelease share one life cycle: until `exit_initialization_mode`
their outputs preview what the parameters (and inputs) set so far give at the start time, so a
master's initialisation iterations see consistent values; then the core is built once, from the
final parameters, and publishes the outputs at the start time. Parameters that are inconsistent
while the master is still setting them (one set, the other not yet) leave the preview as it was;
if they are still inconsistent when initialisation ends, building the core fails there and is
reported as that call's error.

pythonfmu3 0.3.4 does not hand the start time to Python (fmi3EnterInitializationMode drops it), so
the FMI 3.0 versions assume the default experiment's start, 0 s, and refuse a first step elsewhere
(`START_TIME_MATTERS`).
"""

from __future__ import annotations

from typing import Any

from .model import FmuModel


class CoreModel(FmuModel):
    """Subclasses implement `make_core` and `publish_start`; `do_step` uses `self._core`."""

    START_TIME_MATTERS = True

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self._core: Any = None
        self._start_time = 0.0
        self._refresh_on_set = True

    def make_core(self) -> Any:
        """The physics core for the current parameter values; ValueError if they are inconsistent."""
        raise NotImplementedError

    def publish_start(self, core: Any) -> None:
        """Write the outputs `core` gives at `self._start_time` (for the inputs set so far)."""
        raise NotImplementedError

    def setup_experiment(self, start_time: float, stop_time: float | None, tolerance: float | None) -> None:
        self._start_time = start_time
        self._preview()

    def refresh_after_set(self) -> None:
        self._preview()

    def enter_initialization_mode(self) -> None:
        self._preview()

    def exit_initialization_mode(self) -> None:
        self._core = self.make_core()
        self._refresh_on_set = False
        self.publish_start(self._core)

    def _preview(self) -> None:
        if self._core is not None:
            return
        try:
            core = self.make_core()
        except ValueError:
            return
        self.publish_start(core)
