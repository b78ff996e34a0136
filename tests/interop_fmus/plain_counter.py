"""A pythonfmu FMU written as other people write theirs: straight on `Fmi2Slave`, none of our
plumbing (`vtol_fmi`), so none of its way around pythonfmu's exit-time defect (host_exit.py). Our
master must make up for it (tests/fmi/test_pythonfmu_exit.py)."""

from __future__ import annotations

from pythonfmu import Fmi2Causality, Fmi2Slave, Real


class PlainCounter(Fmi2Slave):
    description = "Counts its steps (interoperability tests)"

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self.count = 0.0
        self.register_variable(Real("count", causality=Fmi2Causality.output, description="steps taken"))

    def do_step(self, current_time: float, step_size: float) -> bool:
        self.count += 1.0
        return True
