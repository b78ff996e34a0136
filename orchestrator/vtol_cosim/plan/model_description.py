"""The parts of an FMU's modelDescription the master needs, read once per FMU file.

Co-simulation FMUs of FMI 1.0, 2.0 and 3.0, model-exchange FMUs of FMI 2.0 and 3.0 (the component's
SSD `implementation` chooses when an FMU offers both). The FMU is checked as an archive (entries, size) and
its XML with the same hardened parser as the SSP files (no DTD, no entities) and against the XSD
of its own FMI version before fmpy reads it.

The master's signal types are SSP 1.0's: Real, Integer, Boolean (and String, never connected).
FMI 3.0's types map onto them as SSP 2.0 maps its connector types: Float64 and Float32 are Real,
the integer types and Enumeration are Integer (the master moves Integers as 32-bit values and
refuses, at the call, a value that does not fit). Binary and Clock variables are not signals.

FMI 3.0 arrays: each element of an array variable is a signal of its own, named as FMI 2.0's
structured naming convention names array elements, 1-based and row-major as FMI 3.0 serialises
arrays: `y[1]`, `y[2]` for a vector, `A[1,1]`, `A[1,2]`, ... for a matrix (docs/interop.md). The
sizes are the Dimension starts, or the start values of the structural parameters they reference.
`FmuInfo.variables` holds the array (not a signal itself) and, after it, its elements.
"""

from __future__ import annotations

import copy
import math
import re
from collections import Counter
from dataclasses import dataclass, field, replace
from functools import lru_cache
from pathlib import Path

import numpy as np
from fmpy import platform, platform_tuple, read_model_description, sharedLibraryExtension
from fmpy.model_description import ModelDescription, ModelVariable

from vtol_cosim.errors import ConfigurationError
from vtol_cosim.ssp.archive import file_identity, open_zip, read_entry
from vtol_cosim.ssp.reader import BASE_UNITS, Component, Unit, is_file
from vtol_cosim.ssp.schema import model_description_errors
from vtol_cosim.ssp.xmlsafe import MAX_XML_BYTES, parse_xml_bytes

_C_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")

FMI_TYPES = {
    "Real": "Real",
    "Integer": "Integer",
    "Enumeration": "Integer",
    "Boolean": "Boolean",
    "String": "String",
    "Float64": "Real",
    "Float32": "Real",
    **{f"{sign}Int{bits}": "Integer" for sign in ("", "U") for bits in (8, 16, 32, 64)},
}
FMI_VERSIONS = ("1.0", "2.0", "3.0")
INTERFACES = ("CoSimulation", "ModelExchange")  # FMI 3.0's ScheduledExecution is not run
INTEGER_RANGES = {  # FMI 3.0's integer types: (min, max)
    f"{sign}Int{bits}": (0, 2**bits - 1) if sign else (-(2 ** (bits - 1)), 2 ** (bits - 1) - 1)
    for sign in ("", "U")
    for bits in (8, 16, 32, 64)
}


@dataclass(frozen=True)
class FmuInfo:
    """An FMU's description: variables by name and units by name.

    An FMI 1.0 FMU may declare an internal variable twice (some exporters do; Ecos runs them): such a
    name is left out of `variables` and listed in `twice`, and the checks refuse it where it is used.
    """

    path: Path
    description: ModelDescription
    variables: dict[str, ModelVariable]
    units: dict[str, Unit]
    elements: dict[str, tuple[str, int]] = field(default_factory=dict)  # name -> (array, flat index)
    entries: frozenset[str] = frozenset()  # the FMU archive's entries
    twice: tuple[str, ...] = ()  # FMI 1.0 internal variables declared twice: unusable, left out

    def with_structure(self, sizes: dict[str, int]) -> FmuInfo:
        """This description with structural parameters bound (`sizes`: name -> value): the arrays
        they size have that many elements (FMI 3.0 sets them in configuration mode: Slave)."""
        if not sizes:
            return self
        variables, elements = _signals(self.description, sizes, self.path, self.twice)
        return replace(self, variables=variables, elements=elements)

    def element_of(self, name: str) -> tuple[ModelVariable, int] | None:
        """(the array variable, the row-major index) of an array element's name, None for others."""
        found = self.elements.get(name)
        return None if found is None else (self.variables[found[0]], found[1])

    @property
    def interfaces(self) -> tuple[str, ...]:
        """The interfaces the FMU offers, of `INTERFACES`."""
        description = self.description
        offered = {"CoSimulation": description.coSimulation, "ModelExchange": description.modelExchange}
        return tuple(kind for kind in INTERFACES if offered[kind] is not None)

    @property
    def model_identifier(self) -> str:
        """The modelIdentifier of the co-simulation interface (of model exchange if it has none)."""
        return self.identifier("CoSimulation" if "CoSimulation" in self.interfaces else "ModelExchange")

    def capabilities(self, interface: str):
        """fmpy's description of `interface` (CoSimulation or ModelExchange; None if not offered): its
        canGetAndSetFMUstate, canSerializeFMUstate, ..."""
        return (
            self.description.coSimulation if interface == "CoSimulation" else self.description.modelExchange
        )

    def identifier(self, interface: str) -> str:
        """The modelIdentifier of `interface` (CoSimulation or ModelExchange)."""
        description = self.description
        chosen = description.coSimulation if interface == "CoSimulation" else description.modelExchange
        return chosen.modelIdentifier

    @property
    def fmi_version(self) -> str:
        """ "1.0", "2.0" or "3.0" (any FMI 3.x reads as 3.0)."""
        return fmi_version(self.description.fmiVersion)

    def variable_type(self, variable: ModelVariable) -> str:
        """The SSP type of a variable (Real, Integer, Boolean, String), or its FMI type if it has none."""
        if variable.dimensions:
            return f"{variable.type} array"
        return FMI_TYPES.get(variable.type, variable.type)

    def native_type(self, variable: ModelVariable) -> str:
        """The FMI type whose get and set functions move the variable (FMI 3.0 Enumeration: Int64)."""
        if variable.type == "Enumeration":
            return "Int64" if self.fmi_version == "3.0" else "Integer"
        return variable.type

    def unit_of(self, variable: ModelVariable) -> Unit | None:
        """The variable's unit: its own, else its declared type's (FMI 2.0 and 3.0 allow either)."""
        name = variable.unit or getattr(variable.declaredType, "unit", None)
        if not name:  # unit="": none
            return None
        return self.units.get(name, Unit(name))

    def why_not_settable(self, name: str, between_steps: bool = False) -> str | None:
        """Why FMI forbids setting variable `name` before initialisation (or `between_steps`), or None.

        Before initialisation (after setupExperiment, where the master sets every bound value): a
        fixed or tunable parameter, an input, or any other variable that takes a start value (FMI
        2.0 and 3.0: not constant, initial exact or approx; FMI 1.0: not constant, with a start);
        an FMI 3.0 structural parameter (in configuration mode), an array element with its array.
        Between steps: only inputs and tunable parameters.
        """
        variable = self.variables[name]
        if name in self.elements:  # set with its array's other elements (Slave.set_parameters)
            if between_steps:
                return f"is an element of the array '{self.elements[name][0]}': an array is set whole"
            return self._why_not_by_causality(self.variables[self.elements[name][0]], False)
        if self.variable_type(variable) not in ("Real", "Integer", "Boolean", "String"):
            return f"is {_a(self.variable_type(variable))} variable"
        return self._why_not_by_causality(variable, between_steps)

    def _why_not_by_causality(self, variable: ModelVariable, between_steps: bool) -> str | None:
        causality, variability = variable.causality, variable.variability
        if variability == "constant":
            return "is a constant"
        if between_steps:
            if causality == "input" or (causality == "parameter" and variability == "tunable"):
                return None
            if causality == "parameter":
                return f"is {_a(variability)} parameter: it can be set only before initialisation"
            return f"is {_a(causality)}: only inputs and tunable parameters can be set between steps"
        if causality == "parameter":
            return None if variability in ("fixed", "tunable") else f"is {variability}"
        if causality == "input":
            return None
        if causality == "structuralParameter":  # set in configuration mode (Slave.set_parameters)
            return None if variability in ("fixed", "tunable") else f"is {variability}"
        if self.fmi_version == "1.0":
            takes_start = variable.start is not None
        else:
            takes_start = variable.initial in ("exact", "approx") and causality != "structuralParameter"
        return None if takes_start else f"is {_a(causality)} the FMU calculates (no start value to set)"

    def by_causality(self, causality: str, type_name: str | None = None) -> list[ModelVariable]:
        return [
            v
            for v in self.variables.values()
            if v.causality == causality
            and not v.dimensions
            and (type_name is None or self.variable_type(v) == type_name)
        ]


def chosen_interface(component: Component, info: FmuInfo, ssd: str | Path | None = None) -> str:
    """The interface the master runs a component's FMU through, as its SSD `implementation` says.

    SSP leaves the choice to the importer for "any" (the default): co-simulation when the FMU
    offers it (what the master has always done), else model exchange. "CoSimulation" and
    "ModelExchange" must be offered by the FMU; SSP 2.0's "ScheduledExecution" is refused.
    `ssd`: the file the component is read from, for the message."""
    wanted, offered = component.implementation, info.interfaces
    line = f" (line {component.line})" if component.line else ""
    element = f"ssd:Component '{component.name}'{line}"
    if wanted == "any":
        return offered[0]
    if wanted not in INTERFACES:
        known = ", ".join(("any", *INTERFACES))
        raise ConfigurationError(
            f"implementation={wanted!r} is not supported ({known})", file=ssd, element=element
        )
    if wanted not in offered:
        raise ConfigurationError(
            f"implementation={wanted!r}, but the FMU offers only {' and '.join(offered)}",
            file=ssd,
            element=element,
        )
    binary = _binary(info.fmi_version, info.identifier(wanted))
    if binary not in info.entries:
        raise ConfigurationError(f"FMU has no binary for this platform ({binary})", file=info.path)
    return wanted


def check_tolerance(tolerance: float | None) -> None:
    """A relative tolerance must be a number between 0 and 1 (exclusive), if given."""
    if tolerance is not None and not (math.isfinite(tolerance) and 0 < tolerance < 1):
        raise ConfigurationError(f"must be between 0 and 1, not {tolerance!r}", element="--solver-tolerance")


def _a(word: str) -> str:
    """`a parameter`, `an output`."""
    return f"an {word}" if word[:1].lower() in "aeiou" else f"a {word}"


def fmi_version(text: str | None) -> str:
    """The FMI version a modelDescription's fmiVersion attribute names, as in FMI_VERSIONS, or the text."""
    text = text or ""
    return "3.0" if text.startswith("3.") else text


def _interfaces(root, version: str) -> dict[str, str]:
    """The FMU's interfaces (`CoSimulation`, `ModelExchange`) and the modelIdentifier of each.

    FMI 1.0 model exchange (no Implementation element) and co-simulation through a tool are refused."""
    if version == "1.0":
        if root.find("Implementation/CoSimulation_Tool") is not None:
            raise ConfigurationError("FMI 1.0 co-simulation through a tool is not supported")
        if root.find("Implementation/CoSimulation_StandAlone") is None:
            raise ConfigurationError("not a co-simulation FMU: FMI 1.0 model exchange is not supported")
        return {"CoSimulation": root.get("modelIdentifier", "")}
    return {
        kind: element.get("modelIdentifier", "")
        for kind in INTERFACES
        if (element := root.find(kind)) is not None
    }


def _model_description(path: Path) -> tuple[bytes, frozenset[str]]:
    """modelDescription.xml of an FMU and its entries, after checking the FMU's zip entries and the
    binary of its first interface (co-simulation if it has it: chosen_interface checks another's)."""
    if not is_file(path):
        raise ConfigurationError("FMU not found", file=path)
    with open_zip(path, "FMU (a zip archive with modelDescription.xml)") as zf:
        xml = read_entry(zf, "modelDescription.xml", path, MAX_XML_BYTES)
        names = set(zf.namelist())
    shown = f"{path}!modelDescription.xml"
    root = parse_xml_bytes(xml, shown)
    version = fmi_version(root.get("fmiVersion"))
    if version not in FMI_VERSIONS:
        raise ConfigurationError(
            f"fmiVersion {root.get('fmiVersion')!r} is not supported (FMI 1.0, 2.0 or 3.0)", file=shown
        )
    violations = model_description_errors(xml, version)
    if violations:
        more = f" (and {len(violations) - 1} more)" if len(violations) > 1 else ""
        raise ConfigurationError(f"{violations[0]}{more} (FMI {version} XSD)", file=shown)
    try:
        interfaces = _interfaces(root, version)
    except ConfigurationError as error:
        raise ConfigurationError(error.detail, file=path) from None
    if not interfaces:
        only = " (scheduled execution only)" if root.find("ScheduledExecution") is not None else ""
        raise ConfigurationError(f"neither a co-simulation nor a model-exchange FMU{only}", file=path)
    for model_identifier in interfaces.values():
        if not _C_NAME.fullmatch(model_identifier):
            raise ConfigurationError(f"modelIdentifier {model_identifier!r} is not a C name", file=path)
    binary = _binary(version, next(iter(interfaces.values())))  # co-simulation's, if it has one
    if binary not in names:
        raise ConfigurationError(f"FMU has no binary for this platform ({binary})", file=path)
    return xml, frozenset(names)


def _binary(version: str, model_identifier: str) -> str:
    """The archive entry of the binary of `model_identifier` for this platform."""
    folder = platform_tuple if version == "3.0" else platform
    return f"binaries/{folder}/{model_identifier}{sharedLibraryExtension}"


def read_fmu_info(path: Path) -> FmuInfo:
    """Read and check the modelDescription of an FMU (co-simulation FMI 1.0-3.0, model exchange 2.0, 3.0).

    Checked, in this order: the zip and its entries (as for archives), the hardened parse (no
    DTD), the XSD of its FMI version, a C-name modelIdentifier with a binary for this platform,
    the references fmpy resolves (one it cannot is named), unique variable names, FMI 3.0 value
    references unique, no min above its max (`_check_variables`). Any failure is a
    ConfigurationError naming the FMU. A file read before and not changed since (path, device,
    inode, size, modification time) is not read again: a run reads each FMU twice (seed, plan),
    a branching campaign's flights fly one kept copy (master/kept.py).
    """
    path = Path(path)
    try:
        identity = file_identity(path)
    except (OSError, ValueError):
        return _read_fmu_info(path)  # whatever is wrong with it, said as always
    return _read_fmu_info_once(path, identity)


@lru_cache(maxsize=64)
def _read_fmu_info_once(path: Path, identity: tuple[int, int, int, int]) -> FmuInfo:
    return _read_fmu_info(path)


def _read_fmu_info(path: Path) -> FmuInfo:
    _, entries = _model_description(path)
    try:
        description = read_model_description(str(path), validate=False)
    except KeyError as error:  # fmpy's lookup of a value reference no variable has: its text is the number
        raise ConfigurationError(
            f"modelDescription.xml: value reference {error.args[0]!r} is referred to (in ModelStructure, "
            "a dimension or a clock) but no variable has it",
            file=path,
        ) from None
    except IndexError:  # fmpy's lookup of a ModelStructure index (FMI 2.0) beyond the variables
        raise ConfigurationError(
            "modelDescription.xml: a ModelStructure index refers to no variable", file=path
        ) from None
    except Exception as error:  # noqa: BLE001 - fmpy raises plain Exceptions for malformed descriptions
        raise ConfigurationError(f"modelDescription.xml: {error}", file=path) from None
    counts = Counter(v.name for v in description.modelVariables)
    twice = {n for n, count in counts.items() if count > 1}
    tolerated = fmi_version(description.fmiVersion) == "1.0" and all(
        v.causality in ("internal", "local") for v in description.modelVariables if v.name in twice
    )
    if twice and not tolerated:
        raise ConfigurationError(
            f"two variables are called {min(twice)!r}", file=f"{path}!modelDescription.xml"
        )
    _check_variables(description, f"{path}!modelDescription.xml")
    units = {}
    for unit in description.unitDefinitions:
        base = unit.baseUnit
        units[unit.name] = (
            Unit(unit.name)
            if base is None
            else Unit(
                unit.name,
                tuple(int(getattr(base, b)) for b in BASE_UNITS),
                float(base.factor),
                float(base.offset),
            )
        )
    left_out = tuple(sorted(twice))
    variables, elements = _signals(description, {}, path, left_out)
    return FmuInfo(path, description, variables, units, elements, entries, left_out)


def _check_variables(description, place: str) -> None:
    """FMI 3.0: unique value references (but an `Alias`'s, fmpy lists aliases as variables;
    FMI 1.0 and 2.0 let variables share one: aliases); no min above its max. A ConfigurationError
    naming the first that is not so. (Names given twice: `_read_fmu_info`.)"""
    references: dict[int, str] = {}
    unique_references = fmi_version(description.fmiVersion) == "3.0"
    for variable in description.modelVariables:
        if unique_references and getattr(variable, "alias", None) is None:
            other = references.setdefault(variable.valueReference, variable.name)
            if other != variable.name:
                raise ConfigurationError(
                    f"variables {other!r} and {variable.name!r} have one value reference "
                    f"{variable.valueReference} (FMI 3.0: each its own; an alias is an Alias)",
                    file=place,
                )
        low, high = _number(variable.min), _number(variable.max)
        if low is not None and high is not None and low > high:
            raise ConfigurationError(
                f"variable {variable.name!r}: its min {variable.min} is above its max {variable.max}",
                file=place,
            )


def _number(text) -> float | None:
    try:
        return None if text is None else float(text)
    except (TypeError, ValueError):
        return None


def _signals(
    description: ModelDescription, sizes: dict[str, int], path: Path, left_out: tuple[str, ...] = ()
) -> tuple[dict[str, ModelVariable], dict[str, tuple[str, int]]]:
    """The variables by name (but those `left_out`), each array followed by its elements, and the
    elements' (array, index); an array sized by a structural parameter named in `sizes` takes that
    size, not the start value."""
    names = {v.name for v in description.modelVariables}
    by_reference = {v.valueReference: v for v in description.modelVariables}
    variables: dict[str, ModelVariable] = {}
    elements: dict[str, tuple[str, int]] = {}
    for variable in description.modelVariables:
        if variable.name in left_out:
            continue
        if variable.dimensions and sizes:
            variable = copy.copy(variable)
            variable.shape = tuple(
                int(d.start)
                if d.start is not None
                else int(sizes.get(by_reference[d.valueReference].name, by_reference[d.valueReference].start))
                for d in variable.dimensions
            )
        variables[variable.name] = variable
        for index, element in enumerate(_elements(variable)):
            if element.name in variables or element.name in names:
                raise ConfigurationError(
                    f"array element {element.name!r} has the name of another variable",
                    file=f"{path}!modelDescription.xml",
                )
            variables[element.name] = element
            elements[element.name] = (variable.name, index)
    return variables, elements


def element_name(array: str, index: tuple[int, ...]) -> str:
    """`y[1]`, `A[2,1]`: the element of `array` at the 0-based `index`, named 1-based."""
    return f"{array}[{','.join(str(i + 1) for i in index)}]"


def _elements(variable: ModelVariable) -> list[ModelVariable]:
    """The elements of an array variable, row-major, each a scalar variable of the array's type,
    causality, variability and unit with its own start value (none for a scalar variable)."""
    if not variable.dimensions:
        return []
    shape = tuple(int(d) for d in variable.shape or ())
    starts = (variable.start or "").split()
    size = int(np.prod(shape)) if shape else 0
    if starts and len(starts) not in (1, size):
        starts = []  # not one value per element: no start value to give them
    elements = []
    for k, index in enumerate(np.ndindex(*shape)):
        element = copy.copy(variable)
        element.name, element.dimensions, element.shape = element_name(variable.name, index), [], ()
        element.start = (starts[k] if len(starts) == size else starts[0]) if starts else None
        elements.append(element)
    return elements
