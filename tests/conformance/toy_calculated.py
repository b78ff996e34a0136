"""Calculated toy FMU: calculatedParameter c = 3 k (k a fixed parameter, 2), and y = u over each step."""

from __future__ import annotations

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Real


class Calculated(Fmi2Slave):
    """A calculatedParameter for the master's connections from one (SSP 1.0 §5.3.2.1 allows them)."""

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self.k = 2.0
        self.c = 6.0
        self.u = 0.0
        self.y = 0.0
        self.register_variable(
            Real("k", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed)
        )
        self.register_variable(
            Real(
                "c",
                causality=Fmi2Causality.calculatedParameter,
                variability=Fmi2Variability.fixed,
                initial=Fmi2Initial.calculated,
            )
        )
        self.register_variable(
            Real("u", causality=Fmi2Causality.input, variability=Fmi2Variability.continuous)
        )
        self.register_variable(
            Real("y", causality=Fmi2Causality.output, variability=Fmi2Variability.continuous)
        )

    def exit_initialization_mode(self) -> None:
        self.c = 3.0 * self.k
        self.y = self.u

    def do_step(self, current_time: float, step_size: float) -> bool:
        self.y = self.u
        return True
