"""Text toy FMU: a String output `text_out` = `prefix` + the String input `text_in` at the step's start."""

from __future__ import annotations

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, String


class Text(Fmi2Slave):
    """String signals for the master's String connections (no vtol_fmi: it has Reals, Integers and
    Booleans only)."""

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self.text_in = ""
        self.text_out = ""
        self.prefix = ">"
        self.register_variable(
            String("text_in", causality=Fmi2Causality.input, variability=Fmi2Variability.discrete)
        )
        self.register_variable(
            String("text_out", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete)
        )
        self.register_variable(
            String("prefix", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed)
        )

    def exit_initialization_mode(self) -> None:
        self.text_out = self.prefix + self.text_in

    def do_step(self, current_time: float, step_size: float) -> bool:
        self.text_out = self.prefix + self.text_in
        return True
