"""`VtolSlave`: an `FmuModel` as an FMI 2.0 co-simulation FMU, through pythonfmu.

It declares the variables to pythonfmu and completes the modelDescription that pythonfmu leaves
short: units and their definitions, min/max, and the ModelStructure's output dependencies and
InitialUnknowns.
"""

from __future__ import annotations

from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Fmi2Slave
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Causality, Fmi2Status, Fmi2Variability
from pythonfmu.variables import Boolean, Integer, Real

from .model import FmuModel
from .units import UNITS, units_of
from .variables import Var

_PYTHONFMU_TYPES = {"Real": Real, "Integer": Integer, "Boolean": Boolean}


class VtolSlave(FmuModel, Fmi2Slave):
    """Base of the FMI 2.0 FMUs: a wrapper derives from it (and from its `FmuModel`, if any)."""

    ERROR_STATUS = Fmi2Status.error

    def _declare_model(self) -> None:
        self.default_experiment = DefaultExperiment(
            start_time=0.0, stop_time=self.STOP_TIME, step_size=self.STEP_SIZE
        )

    def _register(self, var: Var) -> None:
        self.register_variable(
            _PYTHONFMU_TYPES[var.type_name](
                var.name,
                causality=Fmi2Causality[var.causality],
                variability=Fmi2Variability[var.variability],
                description=var.description,
            )
        )

    # -- modelDescription ---------------------------------------------------------------------
    def to_xml(self, model_options: dict[str, str] = {}) -> Element:  # noqa: B006 (pythonfmu's signature)
        root = super().to_xml(model_options)
        by_name = {v.name: v for v in self.VARIABLES}
        self._add_unit_definitions(root)
        for element in root.iter("ScalarVariable"):
            var = by_name[element.get("name")]
            typed = element[0]
            if var.type_name == "Real":
                typed.set("unit", var.unit)
            for bound, text in var.bounds().items():
                typed.set(bound, text)
        self._complete_model_structure(root)
        return root

    def _add_unit_definitions(self, root: Element) -> None:
        definitions = Element("UnitDefinitions")
        for unit in units_of(self.VARIABLES, type(self).__name__):
            SubElement(
                SubElement(definitions, "Unit", name=unit),
                "BaseUnit",
                {k: str(e) for k, e in UNITS[unit].items()},
            )
        # FMI 2.0 order: CoSimulation, UnitDefinitions, TypeDefinitions, LogCategories, ...
        position = list(root).index(root.find("CoSimulation")) + 1
        root.insert(position, definitions)

    def _complete_model_structure(self, root: Element) -> None:
        structure = root.find("ModelStructure")
        outputs = structure.find("Outputs")
        if outputs is None:
            return
        initial_unknowns = SubElement(structure, "InitialUnknowns")
        for unknown in outputs:
            unknown.set("dependencies", "")
            SubElement(initial_unknowns, "Unknown", index=unknown.get("index"))
