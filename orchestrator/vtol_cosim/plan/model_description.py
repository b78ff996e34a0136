"""The parts of an FMU's modelDescription the master needs, read once per FMU file.

Co-simulation FMUs of FMI 1.0, 2.0 and 3.0. The FMU is checked as an archive (entries, size) and
its XML with the same hardened parser as the SSP files (no DTD, no entities) and against the XSD
of its own FMI version before fmpy reads it.

The master's signal types are SSP 1.0's: Real, Integer, Boolean (and String, never connected).
FMI 3.0's types map onto them as SSP 2.0 maps its connector types: Float64 and Float32 are Real,
the integer types and Enumeration are Integer (the master moves Integers as 32-bit values and
refuses, at the call, a value that does not fit). FMI 3.0 arrays, Binary and Clock variables are
not signals: they cannot be connected or bound.
"""

from __future__ import annotations

import re
from collections import Counter
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from fmpy import platform, platform_tuple, read_model_description, sharedLibraryExtension
from fmpy.model_description import ModelDescription, ModelVariable

from vtol_cosim.errors import ConfigurationError
from vtol_cosim.ssp.archive import file_identity, open_zip, read_entry
from vtol_cosim.ssp.reader import BASE_UNITS, Unit, is_file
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
    twice: tuple[str, ...] = ()  # FMI 1.0 internal variables declared twice: unusable, left out

    @property
    def model_identifier(self) -> str:
        return self.description.coSimulation.modelIdentifier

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
        2.0 and 3.0: not constant, initial exact or approx; FMI 1.0: not constant, with a start).
        Between steps: only inputs and tunable parameters.
        """
        variable = self.variables[name]
        causality, variability = variable.causality, variable.variability
        if self.variable_type(variable) not in ("Real", "Integer", "Boolean", "String"):
            return f"is {_a(self.variable_type(variable))} variable"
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
        if self.fmi_version == "1.0":
            takes_start = variable.start is not None
        else:
            takes_start = variable.initial in ("exact", "approx") and causality != "structuralParameter"
        return None if takes_start else f"is {_a(causality)} the FMU calculates (no start value to set)"

    def by_causality(self, causality: str, type_name: str | None = None) -> list[ModelVariable]:
        return [
            v
            for v in self.description.modelVariables
            if v.causality == causality and (type_name is None or self.variable_type(v) == type_name)
        ]


def _a(word: str) -> str:
    """`a parameter`, `an output`."""
    return f"an {word}" if word[:1].lower() in "aeiou" else f"a {word}"


def fmi_version(text: str | None) -> str:
    """The FMI version a modelDescription's fmiVersion attribute names, as in FMI_VERSIONS, or the text."""
    text = text or ""
    return "3.0" if text.startswith("3.") else text


def _co_simulation_identifier(root, version: str) -> str | None:
    """The co-simulation modelIdentifier (None if the FMU has no co-simulation interface)."""
    if version == "1.0":
        if root.find("Implementation/CoSimulation_Tool") is not None:
            raise ConfigurationError("FMI 1.0 co-simulation through a tool is not supported")
        standalone = root.find("Implementation/CoSimulation_StandAlone") is not None
        return root.get("modelIdentifier", "") if standalone else None
    co_simulation = root.find("CoSimulation")
    return None if co_simulation is None else co_simulation.get("modelIdentifier", "")


def _model_description(path: Path) -> bytes:
    """modelDescription.xml of an FMU, after checking the FMU's zip entries and its binary."""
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
        model_identifier = _co_simulation_identifier(root, version)
    except ConfigurationError as error:
        raise ConfigurationError(error.detail, file=path) from None
    if model_identifier is None:
        raise ConfigurationError("not a co-simulation FMU (no co-simulation interface)", file=path)
    if not _C_NAME.fullmatch(model_identifier):
        raise ConfigurationError(f"modelIdentifier {model_identifier!r} is not a C name", file=path)
    folder = platform_tuple if version == "3.0" else platform
    binary = f"binaries/{folder}/{model_identifier}{sharedLibraryExtension}"
    if binary not in names:
        raise ConfigurationError(f"FMU has no binary for this platform ({binary})", file=path)
    return xml


def read_fmu_info(path: Path) -> FmuInfo:
    """Read and check the modelDescription of a co-simulation FMU of FMI 1.0, 2.0 or 3.0.

    Checked, in this order: the zip and its entries (as for archives), the hardened parse (no
    DTD), the XSD of its FMI version, a C-name modelIdentifier with a binary for this platform, unique
    variable names. Any failure is a ConfigurationError naming the FMU. A file read before and not
    changed since (path, device, inode, size, modification time) is not read again: a run reads
    each FMU twice (seed, plan), a branching campaign's flights fly one kept copy (master/kept.py).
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
    _model_description(path)
    try:
        description = read_model_description(str(path), validate=False)
    except Exception as error:  # noqa: BLE001 - fmpy raises plain Exceptions for malformed descriptions
        raise ConfigurationError(f"modelDescription.xml: {error}", file=path) from None
    if description.coSimulation is None:
        raise ConfigurationError("not a co-simulation FMU (no co-simulation interface)", file=path)
    counts = Counter(v.name for v in description.modelVariables)
    twice = {n for n, count in counts.items() if count > 1}
    tolerated = fmi_version(description.fmiVersion) == "1.0" and all(
        v.causality in ("internal", "local") for v in description.modelVariables if v.name in twice
    )
    if twice and not tolerated:
        raise ConfigurationError(
            f"two variables are called {min(twice)!r}", file=f"{path}!modelDescription.xml"
        )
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
    variables = {v.name: v for v in description.modelVariables if v.name not in twice}
    return FmuInfo(path, description, variables, units, tuple(sorted(twice)))
