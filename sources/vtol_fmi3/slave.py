"""`Vtol3Slave`: an `FmuModel` as an FMI 3.0 co-simulation FMU, through pythonfmu3.

The same variables, units, descriptions, ranges and behaviour as the FMI 2.0 FMU made from the same
`FmuModel` (`VtolSlave`), rendered to FMI 3.0: Real, Integer and Boolean become Float64, Int32 and
Boolean (as SSP 2.0 maps SSP 1.0's types); the independent variable `time` that FMI 3.0 requires is
added after the model's variables, so every other value reference is the FMI 2.0 one. pythonfmu3
writes the units, InitialUnknowns and Outputs; this class adds min/max and the outputs' (empty)
dependencies. pythonfmu3 finds the FMU's class by the name `Fmi3Slave` among its bases, so a script
declares it as `class Wind(Vtol3Slave, WindModel, Fmi3Slave)`: this class first, to see each step.
"""

from __future__ import annotations

from typing import Any
from xml.etree.ElementTree import Element

from pythonfmu3 import Boolean, DefaultExperiment, Float64, Fmi3Slave, Int32, Unit
from pythonfmu3.enums import Fmi3Causality, Fmi3Status, Fmi3Variability
from vtol_fmi.model import FmuModel
from vtol_fmi.units import UNITS, units_of
from vtol_fmi.variables import Var

_PYTHONFMU3_TYPES = {"Real": Float64, "Integer": Int32, "Boolean": Boolean}
TIME = Var("time", "independent", "s", "Simulation time, the independent variable", 0.0)


class Vtol3Slave(FmuModel, Fmi3Slave):
    """Base of the FMI 3.0 FMUs: the FMU's class derives from it, its `FmuModel` and `Fmi3Slave`."""

    ERROR_STATUS = Fmi3Status.error
    get_float64 = FmuModel.get_real
    set_float64 = FmuModel.set_real
    get_int32 = FmuModel.get_integer
    set_int32 = FmuModel.set_integer

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self._stepped = False  # FMU state, not structure

    def _declare_model(self) -> None:
        self.default_experiment = DefaultExperiment(
            start_time=0.0, stop_time=self.STOP_TIME, step_size=self.STEP_SIZE
        )
        used = units_of(self.interface_variables(), type(self).__name__)
        self.register_units([Unit(unit, **UNITS[unit]) for unit in used])

    def interface_variables(self) -> tuple[Var, ...]:
        return (*self.VARIABLES, TIME)

    def _register(self, var: Var) -> None:
        unit = {"unit": var.unit} if var.type_name == "Real" else {}
        self.register_variable(
            _PYTHONFMU3_TYPES[var.type_name](
                var.name,
                causality=Fmi3Causality[var.causality],
                variability=Fmi3Variability[var.variability],
                description=var.description,
                **unit,
            )
        )

    def do_step(self, current_time: float, step_size: float) -> bool:
        """The model's step, then `time` at its end; a core built for t = 0 refuses a later start."""
        if not self._stepped:
            self._stepped = True
            if self.START_TIME_MATTERS and current_time != 0.0:
                raise ValueError(
                    f"the FMI 3.0 version starts at t = 0 s only (pythonfmu3 does not pass "
                    f"the start time), not at {current_time:.9g} s"
                )
        done = super().do_step(current_time, step_size)
        self.time = current_time + step_size
        return done

    # -- modelDescription ---------------------------------------------------------------------
    def to_xml(self, model_options: dict[str, str] = {}) -> Element:  # noqa: B006 (pythonfmu3's signature)
        root = super().to_xml(model_options)
        by_name = {v.name: v for v in self.interface_variables()}
        for element in root.find("ModelVariables"):
            for bound, text in by_name[element.get("name")].bounds().items():
                element.set(bound, text)
        for output in root.find("ModelStructure").iter("Output"):
            output.set("dependencies", "")
        return root
