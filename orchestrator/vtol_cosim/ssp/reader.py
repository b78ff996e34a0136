"""Read an SSP 1.0 system (an .ssp archive, its unpacked folder, or an .ssd) into frozen dataclasses.

The reader returns plain configuration, nothing that runs: `System` with its `Component`s (FMU,
`Connector`s, `ParameterBinding`s from .ssv files or inline), `Connection`s with their
`LinearTransformation`, the `Unit` definitions and the `DefaultExperiment`. XML is parsed
hardened (`xmlsafe`: no DTD, no entities, no network); archives are unpacked, after every entry
is checked (`archive`), into a private temporary folder that is removed when the `open_system`
context ends. Elements keep the line they were read from (`line`), for messages.
"""

from __future__ import annotations

import math
import re
import stat
import zipfile
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path, PurePosixPath
from typing import TypeVar, overload
from urllib.parse import unquote, urlparse

from lxml import etree

from vtol_cosim.errors import ConfigurationError
from vtol_cosim.ssp import ssp2
from vtol_cosim.ssp.archive import (
    extract_archive,
    file_identity,
    new_private_folder,
    open_zip,
    private_folder,
    read_entry,
    remove_private_folder,
)
from vtol_cosim.ssp.xmlsafe import parse_xml, parse_xml_bytes

__all__ = ["element_name", "extract_archive", "open_system", "parse_xml", "read_ssd", "read_ssv"]

SSD_NS = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC_NS = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV_NS = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
SSM_NS = "http://ssp-standard.org/SSP1/SystemStructureParameterMapping"
SSB_NS = "http://ssp-standard.org/SSP1/SystemStructureSignalDictionary"
OSP_NS = "http://opensimulationplatform.com/SSP/OSPAnnotations"
VC_NS = "https://github.com/vtol-cosim/ssp-annotations"
OSP_ANNOTATION = "com.opensimulationplatform"
VC_ANNOTATION = "org.vtol-cosim"
# Components of the flattened system at most: every real system is far below it, and nested SSD
# references multiply (ten levels of ten references would be 10^10 components).
MAX_COMPONENTS = 10_000
NAMESPACES = {
    "ssd": SSD_NS,
    "ssc": SSC_NS,
    "ssv": SSV_NS,
    "ssm": SSM_NS,
    "ssb": SSB_NS,
    "osp": OSP_NS,
    "vc": VC_NS,
}
SSD_NAME = "SystemStructure.ssd"
BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
TYPE_NAMES = ("Real", "Integer", "Boolean", "String")
VALUE_TYPES = (*TYPE_NAMES, "Enumeration")  # an ssv:Enumeration value is an item's name
PARAMETER_SET_TYPE = "application/x-ssp-parameter-set"
PARAMETER_MAPPING_TYPE = "application/x-ssp-parameter-mapping"
SIGNAL_DICTIONARY_TYPE = "application/x-ssp-signal-dictionary"
FMU_TYPE = "application/x-fmu-sharedlibrary"
SSD_TYPE = "application/x-ssp-definition"  # a component that is another SSD (SSP 1.0 §5.2.3)
SSP_TYPE = "application/x-ssp-package"  # a component that is another SSP archive

MAX_SOURCE_BYTES = 64 * 2**20  # a parameter set or mapping read from inside an FMU

Value = float | int | bool | str


@dataclass(frozen=True)
class Unit:
    """A unit as SSP and FMI define it: SI exponents, and value_SI = factor * value + offset."""

    name: str
    exponents: tuple[int, ...] = (0,) * len(BASE_UNITS)
    factor: float = 1.0
    offset: float = 0.0

    def same_dimension(self, other: Unit) -> bool:
        return self.exponents == other.exponents


@dataclass(frozen=True)
class Connector:
    """A component's connector: `kind` input/output/parameter/calculatedParameter, its type and unit.

    `type_name` is None when the connector has no type element (SSP 1.0 §5.2.1: one "CAN be
    present"): the type is then the FMU variable's. An Enumeration connector names its
    ssc:Enumeration (`enumeration`)."""

    name: str
    kind: str
    type_name: str | None
    unit: str | None = None
    line: int | None = field(default=None, compare=False)
    enumeration: str | None = None  # the ssc:Enumeration of an Enumeration connector
    dimensions: tuple[int | None, ...] = ()  # SSP 2.0 array connector: sizes (None: the FMU's)


@dataclass(frozen=True)
class Enumeration:
    """An ssc:Enumeration of the SSD: its name and (item name, value) pairs."""

    name: str
    items: tuple[tuple[str, int], ...]


@dataclass(frozen=True)
class ParameterValue:
    """One value of a parameter set, with its type and (Real only) optional unit."""

    name: str
    type_name: str
    value: Value
    unit: str | None = None
    line: int | None = field(default=None, compare=False)
    elements: tuple[Value, ...] = ()  # SSP 2.0: an array's values, row-major (plan/arrays.py expands them)


@dataclass(frozen=True)
class LinearTransformation:
    """target = factor * source + offset, in the target's unit: SSP 1.0 §4.5.2.1 applies it after the
    unit conversion ("the value of source is already converted to the target unit"), unless the
    connection or mapping entry suppresses that conversion."""

    factor: float = 1.0
    offset: float = 0.0


@dataclass(frozen=True)
class MappingTransformation:
    """A Boolean, Integer or Enumeration mapping table (SSP 1.0 §4.5.2.2-4): source values found in
    `pairs` become their targets, all others are kept unchanged."""

    type_name: str
    pairs: tuple[tuple[Value, Value], ...]

    def __call__(self, value: Value) -> Value:
        return next((target for source, target in self.pairs if source == value), value)


Transformation = LinearTransformation | MappingTransformation


@dataclass(frozen=True)
class MappingEntry:
    """One ssm:MappingEntry: the source parameter `source` is applied as `target`, transformed."""

    source: str
    target: str
    transformation: Transformation | None = None
    suppress_unit_conversion: bool = False
    line: int | None = field(default=None, compare=False)


@dataclass(frozen=True)
class BoundValue:
    """A value as a binding applies it: its hierarchical name (relative to the binding's holder, the
    prefix prepended, mapped), the value, and the mapping entry that renamed it (None: unmapped)."""

    name: str
    parameter: ParameterValue
    entry: MappingEntry | None = None


@dataclass(frozen=True)
class ParameterBinding:
    """A parameter set bound to a component or a system.

    `scope` is the hierarchical name of the element that holds the binding, with a dot ("" for the
    root system): a value's hierarchical name in the whole system is `scope` + its name. `prefix`
    (SSP 1.0 §5.2.3) "is prepended to all names in the parameter source prior to processing the
    normal name resolution or name mapping rules"; `mapping` (an ssd:ParameterMapping) then names
    the values applied: "only the mapped parameter values are applied, using their mapped-to names".
    `place` names where the values come from (the .ssv file, or the SSD for an inline set), for
    errors; `source` is the .ssv file (None for an inline set).
    """

    name: str
    values: tuple[ParameterValue, ...]
    prefix: str = ""
    place: str = ""
    units: tuple[Unit, ...] = ()
    source: Path | None = None
    scope: str = ""
    mapping: tuple[MappingEntry, ...] | None = None
    mapping_source: Path | None = None

    def variable_of(self, component: str, name: str) -> str | None:
        """The variable of the component of hierarchical name `component` that a bound value's name
        reaches, or None if it names another (SSP 1.0 §5.2.3: "For systems parameter values are
        applied using the hierarchical names of parameters or other variables in the system": the
        value's name in the whole system is `scope` followed by its own)."""
        full, head = self.scope + name, f"{component}."
        return full[len(head) :] if full.startswith(head) else None

    def applied(self) -> list[BoundValue]:
        """The values as SSP applies them: prefix prepended, then the mapping (when there is one)."""
        named = {self.prefix + v.name: v for v in self.values}
        if self.mapping is None:
            return [BoundValue(name, value) for name, value in named.items()]
        return [BoundValue(e.target, named[e.source], e) for e in self.mapping if e.source in named]


@dataclass(frozen=True)
class ContractName:
    """A variable the system knows by another name or unit than its FMU's (a vc:Name of the
    vc:ContractNames annotation): a swapped-in FMU's variable under its contract's name. An output
    is recorded under `name`, in `unit`; a parameter is set by `name` (--set, --vary, --seed), the
    value given in `unit`."""

    variable: str  # the FMU's
    name: str  # the system's
    unit: str | None = None  # the system's (None: the FMU's own)


@dataclass(frozen=True)
class Component:
    """An FMU component: its name, FMU file, connectors, parameter bindings and event-time parameters.

    `name` is hierarchical (`Sub.Engine` inside system `Sub`); `parameter_bindings` are those that
    reach it, in the order they apply (a later value wins): its own, then those of the systems
    around it from the innermost out, as SSP 1.0 §5.2.3 has "bindings at a system level take
    precedence over bindings at a sub-system or component level".

    `event_parameters` (a vtol-cosim annotation) names the parameters whose values are time events of
    the component: the master places a communication point exactly on each. `step_cost` (another)
    is what one communication step of the component costs, in microseconds on the machine it was
    measured on: only the ratios matter, for an algorithm that shares the components between cores.
    `contract_names` (a third) are the names and units the system knows some variables by (a
    swapped-in FMU's, by its contract's).
    """

    name: str
    source: str
    fmu_path: Path
    connectors: tuple[Connector, ...] = ()
    parameter_bindings: tuple[ParameterBinding, ...] = ()
    event_parameters: tuple[str, ...] = ()
    step_cost: float | None = None
    contract_names: tuple[ContractName, ...] = ()
    line: int | None = field(default=None, compare=False)
    implementation: str = "any"  # ssd:Component's implementation: any, CoSimulation, ModelExchange (issue 25)

    @property
    def own_bindings(self) -> tuple[ParameterBinding, ...]:
        """The bindings written on the component itself (the others come from enclosing systems)."""
        return tuple(b for b in self.parameter_bindings if b.scope == f"{self.name}.")

    def connector(self, name: str) -> Connector | None:
        return next((c for c in self.connectors if c.name == name), None)

    def contract_name(self, name: str) -> ContractName | None:
        """What the system's `name` of a variable stands for, if the FMU calls it otherwise."""
        return next((n for n in self.contract_names if n.name == name), None)

    def variable_of(self, name: str) -> str:
        """The FMU's name of the variable the system calls `name`."""
        named = self.contract_name(name)
        return name if named is None else named.variable


@dataclass(frozen=True)
class Passage:
    """A system connector a flattened connection passes through (its hierarchical name and unit),
    with the transformation of the connection that leaves it."""

    connector: str
    unit: str | None = None
    transformation: Transformation | None = None
    suppress_unit_conversion: bool = False
    line: int | None = field(default=None, compare=False)


@dataclass(frozen=True)
class Connection:
    """A signal from an output connector of a component to an input connector of another.

    Read from the SSD in the direction of the data flow (SSP 1.0 §5.3.2: "the terms start and end
    ... do not denote directionality of the data flow": the connectors' kinds give it), and, across
    nested systems, flattened: `via` lists the system connectors passed on the way, each with the
    connection that leaves it; `transformation` belongs to the first connection.
    """

    start_element: str
    start_connector: str
    end_element: str
    end_connector: str
    transformation: Transformation | None = None
    suppress_unit_conversion: bool = False
    line: int | None = field(default=None, compare=False)
    via: tuple[Passage, ...] = ()

    @property
    def transformations(self) -> tuple[Transformation, ...]:
        """The transformations on the way, in the order they apply (the first connection's first)."""
        hops = (self.transformation, *(p.transformation for p in self.via))
        return tuple(t for t in hops if t is not None)

    @property
    def start(self) -> str:
        """`Element.connector`; a root system connector (a value's way, `SystemConnector`) by its name."""
        return f"{self.start_element}.{self.start_connector}" if self.start_element else self.start_connector

    @property
    def end(self) -> str:
        return f"{self.end_element}.{self.end_connector}"


@dataclass(frozen=True)
class SystemConnector:
    """A connector of a system (the root's own or a nested system's), by hierarchical name, and the
    flattened connections from it to the component connectors it feeds (`start_element` is the
    system's hierarchical name, "" for the root): a value bound to it goes there (SSP 1.0 §5.2.3:
    "All kinds of system connectors can be parameterized")."""

    name: str
    connector: Connector
    feeds: tuple[Connection, ...] = ()


@dataclass(frozen=True)
class DefaultExperiment:
    """Start and stop time [s]; the step [s] from the OSP annotation when given."""

    start_time: float = 0.0
    stop_time: float | None = None
    step_size: float | None = None


@dataclass(frozen=True)
class System:
    """The whole configuration read from one SSD."""

    name: str
    ssd_path: Path
    components: tuple[Component, ...]
    connections: tuple[Connection, ...]
    units: tuple[Unit, ...] = ()
    default_experiment: DefaultExperiment = field(default_factory=DefaultExperiment)
    archive: Path | None = None
    bindings: tuple[ParameterBinding, ...] = ()
    system_connectors: tuple[SystemConnector, ...] = ()
    enumerations: tuple[Enumeration, ...] = ()
    dictionary_files: tuple[Path, ...] = ()  # the .ssb files of its signal dictionaries
    definition_files: tuple[Path, ...] = ()  # the SSDs its components of type SSD_TYPE are
    private_folders: tuple[Path, ...] = field(default=(), compare=False)  # SSP_TYPE ones, unpacked

    @property
    def bindings_everywhere(self) -> tuple[ParameterBinding, ...]:
        """Every binding of the system, its sub-systems and its components, each once."""
        return self.bindings + tuple(b for c in self.components for b in c.own_bindings)

    def display(self, text: str | Path) -> str:
        """A path (or a message) with the private extraction folder shown as `archive.ssp!`."""
        if self.archive is None:
            return str(text)
        return str(text).replace(f"{self.ssd_path.parent}/", f"{self.archive}!")

    def component(self, name: str) -> Component | None:
        return next((c for c in self.components if c.name == name), None)

    def system_connector(self, name: str) -> SystemConnector | None:
        """The system connector of hierarchical name `name` (`Sub.in`; the root's own: `in`)."""
        return next((c for c in self.system_connectors if c.name == name), None)

    def unit(self, name: str) -> Unit | None:
        return next((u for u in self.units if u.name == name), None)


# -- elements and attributes ------------------------------------------------------------------
_DOUBLE = re.compile(r"[+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?", re.ASCII)
_INT = re.compile(r"[+-]?\d{1,10}", re.ASCII)
_UNSAFE_NAME = re.compile(r"[/\\\x00-\x1f\x7f]")
INT32 = (-(2**31), 2**31 - 1)


_Named = TypeVar("_Named")


def _q(prefix: str, name: str) -> str:
    return f"{{{NAMESPACES[prefix]}}}{name}"


def element_name(element: etree._Element) -> str:
    """`ssd:Component 'Plant' (line 12)`: how errors name an element."""
    qname = etree.QName(element)
    prefix = next((p for p, ns in NAMESPACES.items() if ns == qname.namespace), "")
    label = f"{prefix}:{qname.localname}" if prefix else qname.localname
    name = element.get("name")
    where = f" '{name}'" if name is not None else ""
    return f"{label}{where} (line {element.sourceline})"


def _required(element: etree._Element, attribute: str, file: Path) -> str:
    value = element.get(attribute)
    if value is None or not value.strip():
        raise ConfigurationError(
            f"attribute '{attribute}' is missing", file=file, element=element_name(element)
        )
    return value


@overload
def _float(element: etree._Element, attribute: str, file: Path, default: float) -> float: ...
@overload
def _float(element: etree._Element, attribute: str, file: Path, default: None = None) -> float | None: ...
def _float(element: etree._Element, attribute: str, file: Path, default: float | None = None) -> float | None:
    """A finite xs:double attribute (INF and NaN refused), or `default` if it is absent."""
    text = element.get(attribute)
    if text is None:
        return default
    value = float(text) if _DOUBLE.fullmatch(text.strip()) else math.nan
    if not math.isfinite(value):
        raise ConfigurationError(
            f"attribute '{attribute}' is not a finite number: {text!r}",
            file=file,
            element=element_name(element),
        )
    return value


def _int(element: etree._Element, attribute: str, file: Path, default: int) -> int:
    """A 32-bit xs:int attribute, or `default` if it is absent."""
    text = element.get(attribute)
    if text is None:
        return default
    if not _INT.fullmatch(text.strip()) or not INT32[0] <= int(text) <= INT32[1]:
        raise ConfigurationError(
            f"attribute '{attribute}' is not a 32-bit integer: {text!r}",
            file=file,
            element=element_name(element),
        )
    return int(text)


def _boolean(element: etree._Element, attribute: str, file: Path, default: bool) -> bool:
    """An xs:boolean attribute (true, false, 1, 0), or `default` if it is absent."""
    text = element.get(attribute)
    if text is None:
        return default
    if text.strip() not in ("true", "false", "1", "0"):
        raise ConfigurationError(
            f"attribute '{attribute}' is not a boolean (true or false): {text!r}",
            file=file,
            element=element_name(element),
        )
    return text.strip() in ("true", "1")


# -- units and parameter sets -------------------------------------------------------------------
def _second_of_a_name(elements: Sequence[_Named], names: list[str]) -> _Named | None:
    """The first element whose name an earlier one already has (None if every name is unique);
    linear, for the 80 000 names a hostile .ssv may hold."""
    seen: set[str] = set()
    for element, name in zip(elements, names):
        if name in seen:
            return element
        seen.add(name)
    return None


def _read_units(units_element: etree._Element | None, file: Path) -> tuple[Unit, ...]:
    if units_element is None:
        return ()
    units = []
    for unit in units_element.findall("ssc:Unit", NAMESPACES):
        base = unit.find("ssc:BaseUnit", NAMESPACES)
        if base is None:
            raise ConfigurationError("ssc:BaseUnit is missing", file=file, element=element_name(unit))
        exponents = tuple(_int(base, b, file, 0) for b in BASE_UNITS)
        factor = _float(base, "factor", file, 1.0)
        if factor == 0.0:
            raise ConfigurationError("BaseUnit factor must not be 0", file=file, element=element_name(unit))
        units.append(
            Unit(_required(unit, "name", file), exponents, factor, _float(base, "offset", file, 0.0))
        )
    return tuple(units)


def _read_enumerations(element: etree._Element | None, file: Path) -> tuple[Enumeration, ...]:
    if element is None:
        return ()
    return tuple(
        Enumeration(
            _required(e, "name", file),
            tuple(
                (_required(i, "name", file), _int(i, "value", file, 0))
                for i in e.findall("ssc:Item", NAMESPACES)
            ),
        )
        for e in element.findall("ssc:Enumeration", NAMESPACES)
    )


def _parameter_value(parameter: etree._Element, file: Path) -> ParameterValue:
    name = _required(parameter, "name", file)
    line = parameter.sourceline
    ssp2_value = ssp2.parameter_value(parameter, file)  # FMI 3.0 types, array values (SSP 2.0)
    if ssp2_value is not None:
        kind, values, unit = ssp2_value
        return ParameterValue(name, kind, values[0], unit, line, values if len(values) > 1 else ())
    typed_values = [parameter.find(f"ssv:{t}", NAMESPACES) for t in VALUE_TYPES]
    given = [(t, v) for t, v in zip(VALUE_TYPES, typed_values) if v is not None]
    if len(given) != 1:
        raise ConfigurationError(
            "needs exactly one ssv:Real, ssv:Integer, ssv:Boolean, ssv:String or ssv:Enumeration value",
            file=file,
            element=element_name(parameter),
        )
    type_name, typed = given[0]
    if typed.get("value") is None:
        raise ConfigurationError("attribute 'value' is missing", file=file, element=element_name(typed))
    if type_name == "Real":
        unit = typed.get("unit") or None  # unit="" (as tools write it): no unit
        return ParameterValue(name, type_name, _float(typed, "value", file, 0.0), unit, line)
    if type_name == "Integer":
        return ParameterValue(name, type_name, _int(typed, "value", file, 0), line=line)
    if type_name == "Boolean":
        return ParameterValue(name, type_name, _boolean(typed, "value", file, False), line=line)
    return ParameterValue(name, type_name, typed.get("value"), line=line)


def read_parameter_set(
    root: etree._Element, file: Path
) -> tuple[str, tuple[ParameterValue, ...], tuple[Unit, ...]]:
    """(name, values, units) of an ssv:ParameterSet element."""
    if root.tag != _q("ssv", "ParameterSet"):
        raise ConfigurationError(f"expected ssv:ParameterSet, found {element_name(root)}", file=file)
    parameters = root.find("ssv:Parameters", NAMESPACES)
    elements = [] if parameters is None else parameters.findall("ssv:Parameter", NAMESPACES)
    values = tuple(_parameter_value(p, file) for p in elements)
    twice = _second_of_a_name(elements, [v.name for v in values])
    if twice is not None:
        raise ConfigurationError(
            "given twice in one parameter set (SSP: the names of a set are unique)",
            file=file,
            element=element_name(twice),
        )
    return root.get("name", ""), values, _read_units(root.find("ssv:Units", NAMESPACES), file)


def read_ssv(path: Path) -> ParameterBinding:
    """A standalone .ssv file as an (unprefixed) binding."""
    name, values, units = read_parameter_set(parse_xml(path), path)
    return ParameterBinding(name, values, "", str(path), units, path)


# -- the SSD --------------------------------------------------------------------------------------
def is_file(path: Path) -> bool:
    """Path.is_file, False (not an exception) for names the OS refuses (too long, NUL)."""
    try:
        return path.is_file()
    except (OSError, ValueError):
        return False


def _resolve_uri(uri: str, base_dir: Path, file: Path, element: etree._Element, sealed: bool) -> Path:
    """A relative URI of the SSD as a path under `base_dir`; absolute URIs are refused, and so are
    URIs leading out of `base_dir` when it is `sealed` (an unpacked archive). An SSD in a folder
    of the user's own may reach files beside the folder, as other masters' examples do."""
    try:
        parsed = urlparse(uri)
    except ValueError as error:
        raise ConfigurationError(
            f"bad URI {uri!r}: {error}", file=file, element=element_name(element)
        ) from None
    if parsed.scheme not in ("", "file") or parsed.netloc:
        raise ConfigurationError(
            f"only relative file URIs are supported, not {uri!r}", file=file, element=element_name(element)
        )
    relative = PurePosixPath(unquote(parsed.path))
    escapes = sealed and ".." in relative.parts
    if relative.is_absolute() or escapes or "\x00" in str(relative) or not relative.parts:
        raise ConfigurationError(
            f"URI {uri!r} points outside the system's folder", file=file, element=element_name(element)
        )
    return base_dir.joinpath(*relative.parts)


def _read_transformation(element: etree._Element, file: Path) -> Transformation | None:
    """The ssc transformation child of a connection or mapping entry (SSP 1.0 §4.5.2), if any."""
    linear = element.find("ssc:LinearTransformation", NAMESPACES)
    if linear is not None:
        return LinearTransformation(_float(linear, "factor", file, 1.0), _float(linear, "offset", file, 0.0))
    for type_name in ("Boolean", "Integer", "Enumeration"):
        table = element.find(f"ssc:{type_name}MappingTransformation", NAMESPACES)
        if table is None:
            continue
        pairs: list[tuple[Value, Value]] = []
        for entry in table.findall("ssc:MapEntry", NAMESPACES):
            if type_name == "Boolean":
                pair: tuple[Value, Value] = (
                    _boolean(entry, "source", file, False),
                    _boolean(entry, "target", file, False),
                )
            elif type_name == "Integer":
                pair = (_int(entry, "source", file, 0), _int(entry, "target", file, 0))
            else:
                pair = (_required(entry, "source", file), _required(entry, "target", file))
            if any(pair[0] == known for known, _ in pairs):
                raise ConfigurationError(
                    "two ssc:MapEntry elements map the same source value (SSP 1.0 §4.5.2: unambiguous)",
                    file=file,
                    element=element_name(entry),
                )
            pairs.append(pair)
        return MappingTransformation(type_name, tuple(pairs))
    return None


def _read_mapping(root: etree._Element, file: Path) -> tuple[MappingEntry, ...]:
    """The entries of an ssm:ParameterMapping; two mapped to one name are refused (SSP 1.0 §7.1)."""
    if root.tag != _q("ssm", "ParameterMapping"):
        raise ConfigurationError(f"expected ssm:ParameterMapping, found {element_name(root)}", file=file)
    entries: list[MappingEntry] = []
    for entry in root.findall("ssm:MappingEntry", NAMESPACES):
        for attribute in ("source", "target"):  # present; empty is allowed (it then maps nothing)
            if entry.get(attribute) is None:
                _required(entry, attribute, file)
        mapped = MappingEntry(
            entry.get("source", ""),
            entry.get("target", ""),
            _read_transformation(entry, file),
            _boolean(entry, "suppressUnitConversion", file, False),
            entry.sourceline,
        )
        if mapped.source and any(e.source and e.target == mapped.target for e in entries):
            raise ConfigurationError(
                "a second parameter mapped to this target (SSP 1.0 §7.1: implementations MUST NOT map "
                "multiple parameters to the same name)",
                file=file,
                element=element_name(entry),
            )
        entries.append(mapped)
    return tuple(entries)


@dataclass(frozen=True)
class _Place:
    """Where an SSD element's sources resolve: the SSD's folder, or inside the component's FMU."""

    base_dir: Path
    file: Path
    shown: System
    fmu: Path | None = None
    definitions: tuple[Path, ...] = ()  # the SSD files being read, the outermost first
    component_dir: Path | None = None  # where sourceBase="component" resolves for an SSD component


def _source_xml(
    element: etree._Element, what: str, place: _Place
) -> tuple[etree._Element, Path, Path | None] | None:
    """(root, shown path, file) of the document an element's `source` names (None without one),
    resolved against the SSD or, with sourceBase="component", inside the component's FMU."""
    source = element.get("source")
    if source is None:
        return None
    base = element.get("sourceBase", "SSD")
    sealed = place.shown.archive is not None
    if base == "component" and place.component_dir is not None:  # inside the SSD or SSP component
        base, sealed, place = "SSD", True, replace(place, base_dir=place.component_dir)
    if base == "component":
        if place.fmu is None:
            raise ConfigurationError(
                'sourceBase="component" outside a component (SSP 1.0: it resolves against the component)',
                file=place.file,
                element=element_name(element),
            )
        entry = _resolve_uri(source, Path("."), place.file, element, True).as_posix()
        shown_path = Path(f"{place.shown.display(place.fmu)}!{entry}")
        if not is_file(place.fmu):
            raise ConfigurationError(
                f"FMU {place.fmu.name} not found", file=place.file, element=element_name(element)
            )
        with open_zip(place.fmu, "FMU (zip)") as zf:
            if entry not in zf.namelist():
                raise ConfigurationError(
                    f'{what} {source!r} not found in the FMU {place.fmu.name} (sourceBase="component")',
                    file=place.file,
                    element=element_name(element),
                )
            data = read_entry(zf, entry, place.fmu, MAX_SOURCE_BYTES)
        return parse_xml_bytes(data, shown_path), shown_path, None
    if base != "SSD":
        raise ConfigurationError(
            f"sourceBase {base!r} is neither SSD nor component",
            file=place.file,
            element=element_name(element),
        )
    path = _resolve_uri(source, place.base_dir, place.file, element, sealed)
    if not is_file(path):
        raise ConfigurationError(
            f"{what} {source!r} not found", file=place.file, element=element_name(element)
        )
    shown_path = Path(place.shown.display(path))
    return parse_xml(path, shown_path), shown_path, path


def _read_binding_mapping(
    binding: etree._Element, place: _Place
) -> tuple[tuple[MappingEntry, ...] | None, Path | None]:
    mapping = binding.find("ssd:ParameterMapping", NAMESPACES)
    if mapping is None:
        return None, None
    kind = mapping.get("type", PARAMETER_MAPPING_TYPE)
    if kind != PARAMETER_MAPPING_TYPE:
        raise ConfigurationError(
            f"parameter mapping type {kind!r} is not supported (only {PARAMETER_MAPPING_TYPE})",
            file=place.file,
            element=element_name(mapping),
        )
    found = _source_xml(mapping, "parameter mapping", place)
    if found is not None:
        root, shown_path, path = found
        return _read_mapping(root, shown_path), path
    inline = mapping.find("ssm:ParameterMapping", NAMESPACES)
    if inline is None:
        raise ConfigurationError(
            "neither a source nor an inline ssm:ParameterMapping",
            file=place.file,
            element=element_name(mapping),
        )
    return _read_mapping(inline, place.file), None


def _read_bindings(holder: etree._Element, scope: str, place: _Place) -> tuple[ParameterBinding, ...]:
    """The parameter bindings an element (component or system) holds; `scope` is its hierarchical
    name with a dot ("" for the root system)."""
    bindings = []
    container = holder.find("ssd:ParameterBindings", NAMESPACES)
    file = place.file
    for binding in [] if container is None else container.findall("ssd:ParameterBinding", NAMESPACES):
        kind = binding.get("type", PARAMETER_SET_TYPE)
        if kind != PARAMETER_SET_TYPE:
            raise ConfigurationError(
                f"parameter binding type {kind!r} is not supported (only {PARAMETER_SET_TYPE})",
                file=file,
                element=element_name(binding),
            )
        prefix = binding.get("prefix", "")
        values_element = binding.find("ssd:ParameterValues", NAMESPACES)
        inline = None if values_element is None else next(values_element.iterchildren(etree.Element), None)
        if binding.get("source") is not None and values_element is not None:
            raise ConfigurationError(
                "both a source and inline ssd:ParameterValues (SSP 1.0 §5.2.3: these MUST NOT be "
                "present with a source)",
                file=file,
                element=element_name(binding),
            )
        mapping, mapping_source = _read_binding_mapping(binding, place)
        found = _source_xml(binding, "parameter set", place)
        if found is not None:
            root, shown_path, path = found
            name, values, units = read_parameter_set(root, shown_path)
            where = str(path) if path is not None else str(shown_path)
        elif inline is not None:
            name, values, units = read_parameter_set(inline, file)
            where, path = f"{file}: {element_name(binding)}", None
        else:
            raise ConfigurationError(
                "neither a source nor inline ssd:ParameterValues", file=file, element=element_name(binding)
            )
        bindings.append(
            ParameterBinding(name, values, prefix, where, units, path, scope, mapping, mapping_source)
        )
    return tuple(bindings)


def _read_connector(connector: etree._Element, file: Path) -> Connector:
    name = _required(connector, "name", file)
    kind = _required(connector, "kind", file)
    ssp2_type = ssp2.connector_type(connector, file)  # FMI 3.0 types, arrays (SSP 2.0)
    if ssp2_type is not None:
        type_name, unit, dimensions, enumeration = ssp2_type
        return Connector(name, kind, type_name, unit, connector.sourceline, enumeration, dimensions)
    for type_name in TYPE_NAMES:
        typed = connector.find(f"ssc:{type_name}", NAMESPACES)
        if typed is not None:
            unit = (typed.get("unit") or None) if type_name == "Real" else None  # unit="": none
            return Connector(name, kind, type_name, unit, connector.sourceline)
    enumeration = connector.find("ssc:Enumeration", NAMESPACES)
    if enumeration is not None:
        return Connector(
            name, kind, "Enumeration", None, connector.sourceline, _required(enumeration, "name", file)
        )
    if connector.find("ssc:Binary", NAMESPACES) is not None:
        raise ConfigurationError(
            "ssc:Binary connectors are not supported", file=file, element=element_name(connector)
        )
    return Connector(name, kind, None, None, connector.sourceline)


def _read_connectors(element: etree._Element, file: Path, owner: str) -> tuple[Connector, ...]:
    container = element.find("ssd:Connectors", NAMESPACES)
    elements = [] if container is None else container.findall("ssd:Connector", NAMESPACES)
    connectors = tuple(_read_connector(c, file) for c in elements)
    duplicate = _second_of_a_name(elements, [c.name for c in connectors])
    if duplicate is not None:
        raise ConfigurationError(
            f"two connectors of the {owner} have this name", file=file, element=element_name(duplicate)
        )
    return connectors


def _vc_annotation(element: etree._Element, tag: str) -> etree._Element | None:
    """The element `vc:<tag>` of the component's vtol-cosim annotation, if it has one."""
    for annotation in element.findall("ssd:Annotations/ssc:Annotation", NAMESPACES):
        if annotation.get("type") == VC_ANNOTATION:
            found = annotation.find(f"{{{VC_NS}}}{tag}")
            if found is not None:
                return found
    return None


def _contract_names(component: etree._Element, file: Path) -> tuple[ContractName, ...]:
    """The vc:Name elements of the component's vc:ContractNames annotation."""
    found = _vc_annotation(component, "ContractNames")
    names = [] if found is None else found.iterfind(f"{{{VC_NS}}}Name")
    return tuple(
        ContractName(_required(n, "variable", file), _required(n, "name", file), n.get("unit")) for n in names
    )


def _step_cost(component: etree._Element, file: Path) -> float | None:
    cost = _vc_annotation(component, "StepCost")
    if cost is None:
        return None
    text = cost.get("microseconds", "")
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise ConfigurationError(
            f"microseconds must be a positive number, not {text!r}", file=file, element=element_name(cost)
        )
    return value


def _checked_name(element: etree._Element, file: Path) -> str:
    name = _required(element, "name", file)
    if _UNSAFE_NAME.search(name) or name.strip() in (".", ".."):
        raise ConfigurationError(
            "an element name may not hold '/', '\\', control characters or be '.' or '..'",
            file=file,
            element=element_name(element),
        )
    return name


def _read_component(
    component: etree._Element, scope: str, enclosing: tuple[ParameterBinding, ...], place: _Place
) -> Component:
    file = place.file
    name = scope + _checked_name(component, file)
    source = _required(component, "source", file)
    kind = component.get("type", FMU_TYPE)
    if kind != FMU_TYPE:
        raise ConfigurationError(
            f"component type {kind!r} is not supported (FMUs, SSDs and SSPs only)",
            file=file,
            element=element_name(component),
        )
    fmu_path = _resolve_uri(source, place.base_dir, file, component, place.shown.archive is not None)
    events = _vc_annotation(component, "EventTimes")
    event_parameters = () if events is None else tuple((events.get("parameters") or "").split())
    own = _read_bindings(component, f"{name}.", replace(place, fmu=fmu_path))
    return Component(
        name=name,
        source=source,
        fmu_path=fmu_path,
        connectors=_read_connectors(component, file, "component"),
        parameter_bindings=own + enclosing,
        event_parameters=event_parameters,
        step_cost=_step_cost(component, file),
        contract_names=_contract_names(component, file),
        line=component.sourceline,
        implementation=component.get("implementation", "any"),  # chosen in plan/model_description.py
    )


# -- the hierarchy, flattened ------------------------------------------------------------------
_EMITS = {"output": True, "calculatedParameter": True, "input": False, "parameter": False}
_Node = tuple[str, str, bool]  # (hierarchical element name, connector, is a system's connector)


@dataclass(frozen=True)
class _Edge:
    """One ssd:Connection, from the end the data leaves to the end it enters."""

    source: _Node
    target: _Node
    transformation: Transformation | None
    suppress: bool
    line: int | None


@dataclass
class _Tree:
    """What reading the systems collects: components, connections, bindings, system connectors."""

    components: list[Component] = field(default_factory=list)
    edges: list[_Edge] = field(default_factory=list)
    bindings: list[ParameterBinding] = field(default_factory=list)
    connectors: dict[_Node, Connector] = field(default_factory=dict)
    entries: dict[_Node, Connector] = field(default_factory=dict)
    units: list[Unit] = field(default_factory=list)
    dictionary_files: list[Path] = field(default_factory=list)
    enumerations: list[Enumeration] = field(default_factory=list)
    definition_files: list[Path] = field(default_factory=list)
    private_folders: list[Path] = field(default_factory=list)
    # each SSD or SSP a component references, read once however often it is referenced: the
    # parsed root and its shown name, by the referenced file's resolved path
    definitions: dict[Path, tuple[etree._Element, Path, Path, System]] = field(default_factory=dict)


def _read_dictionaries(system: etree._Element, scope: str, place: _Place, tree: _Tree) -> dict[str, str]:
    """The signal dictionaries a system defines (SSP 1.0 §5.3.3): name -> the node name their entries
    have (`Sys.Bus/`), the entries (typed as connectors) and their units put into `tree`."""
    found: dict[str, str] = {}
    for dictionary in system.findall("ssd:SignalDictionaries/ssd:SignalDictionary", NAMESPACES):
        name = _required(dictionary, "name", place.file)
        kind = dictionary.get("type", SIGNAL_DICTIONARY_TYPE)
        if kind != SIGNAL_DICTIONARY_TYPE:
            raise ConfigurationError(
                f"signal dictionary type {kind!r} is not supported (only {SIGNAL_DICTIONARY_TYPE})",
                file=place.file,
                element=element_name(dictionary),
            )
        source = _source_xml(dictionary, "signal dictionary", replace(place, fmu=None))
        if source is not None:
            root, file = source[0], source[1]
            if source[2] is not None:
                tree.dictionary_files.append(source[2])
        else:
            root, file = dictionary.find("ssb:SignalDictionary", NAMESPACES), place.file
            if root is None:
                raise ConfigurationError(
                    "neither a source nor an inline ssb:SignalDictionary",
                    file=place.file,
                    element=element_name(dictionary),
                )
        if root.tag != _q("ssb", "SignalDictionary"):
            raise ConfigurationError(f"expected ssb:SignalDictionary, found {element_name(root)}", file=file)
        node = f"{scope}{name}/"
        for entry in root.findall("ssb:DictionaryEntry", NAMESPACES):
            typed = _read_connector(_with_kind(entry), file)
            tree.entries[(node, typed.name, True)] = typed
        tree.units.extend(_read_units(root.find("ssb:Units", NAMESPACES), file))
        found[name] = node
    return found


def _with_kind(entry: etree._Element) -> etree._Element:
    """A dictionary entry as a connector element of kind inout (the kind its references give)."""
    copy = etree.fromstring(etree.tostring(entry))
    copy.set("kind", "inout")
    return copy


def _read_connection(
    connection: etree._Element,
    scope: str,
    kinds: dict[tuple[str | None, str], tuple[_Node, str | None]],
    file: Path,
) -> _Edge:
    """An ssd:Connection of the system at `scope` as an edge in the direction of its data flow.

    `kinds` maps (element or None for the system itself, connector) to the node and connector kind.
    SSP 1.0 §5.3.2: start and end "do not denote directionality of the data flow. That is determined
    by ... their kind attributes": an element's output or calculatedParameter and the system's own
    input or parameter are where data leaves; written the other way round, the ends are swapped.
    """
    ends = []
    for end in ("start", "end"):
        element = connection.get(f"{end}Element") or None  # "" as OMSimulator writes it: the system
        connector = _required(connection, f"{end}Connector", file)
        node, kind = kinds.get((element, connector), ((f"{scope}{element}", connector, False), None))
        if element is None and (None, connector) not in kinds:
            raise ConfigurationError(
                f"the system has no connector '{connector}'", file=file, element=element_name(connection)
            )
        if (element, "") in kinds and (element, connector) not in kinds:  # a system or dictionary reference
            raise ConfigurationError(
                f"'{element}' has no connector '{connector}'", file=file, element=element_name(connection)
            )
        emits = _EMITS.get(kind or "")
        ends.append((node, emits if element is not None or emits is None else not emits))
    transformation = _read_transformation(connection, file)  # its type checked against the FMUs'
    (start, start_emits), (end_node, end_emits) = ends
    if start_emits is False and end_emits is True:
        start, end_node = end_node, start
    suppress = _boolean(connection, "suppressUnitConversion", file, False)
    return _Edge(start, end_node, transformation, suppress, connection.sourceline)


def _read_definition_file(
    path: Path, what: str, place: _Place, tree: _Tree
) -> tuple[etree._Element, Path, Path, System]:
    """An SSD or SSP a component references, read (an SSP unpacked) the first time it is met: its
    root, the SSD's path, the name it is shown by and the system that shows it; its units and
    enumerations join the system's once."""
    displayed = place.shown
    if what == "SSP":
        folder = new_private_folder("vtol_ssp_")
        tree.private_folders.append(folder)
        extract_archive(path, folder)
        displayed = System("", folder / SSD_NAME, (), (), archive=Path(place.shown.display(path)))
        path = folder / SSD_NAME
        if not is_file(path):
            raise ConfigurationError(f"archive has no {SSD_NAME} at its root", file=displayed.archive)
    shown = Path(displayed.display(path))
    root = parse_xml(path, shown)
    system = root.find("ssd:System", NAMESPACES)
    if root.tag != _q("ssd", "SystemStructureDescription") or system is None:
        raise ConfigurationError("expected ssd:SystemStructureDescription with an ssd:System", file=shown)
    tree.definition_files.append(path)
    tree.units.extend(_read_units(root.find("ssd:Units", NAMESPACES), shown))
    tree.enumerations.extend(_read_enumerations(root.find("ssd:Enumerations", NAMESPACES), shown))
    return root, path, shown, displayed


def _read_definition(
    component: etree._Element,
    scope: str,
    enclosing: tuple[ParameterBinding, ...],
    place: _Place,
    tree: _Tree,
) -> tuple[Connector, ...]:
    """A component whose source is another SSD (SSD_TYPE) or SSP (SSP_TYPE: unpacked into a private
    folder, `System.private_folders`), read at `scope` (its hierarchical name and a dot) as SSP 1.0
    §5.2.3 says: "as if the top-level system of the SSD/SSP was present in the enclosing system
    instead of the component", its own bindings "treated as if they were present in the top-level
    system ... after all parameter bindings of the system". The referenced SSD's URIs resolve against
    it, its units and enumerations join the system's; returns its connectors (the component's must be
    among them)."""
    file = place.file
    source = _required(component, "source", file)
    what = "SSP" if component.get("type") == SSP_TYPE else "SSD"
    path = _resolve_uri(source, place.base_dir, file, component, place.shown.archive is not None)
    if not is_file(path):
        raise ConfigurationError(f"{what} {source!r} not found", file=file, element=element_name(component))
    if any(path.resolve() == p.resolve() for p in place.definitions):
        raise ConfigurationError(
            f"{what} {source!r} contains itself (through its components)",
            file=file,
            element=element_name(component),
        )
    definitions = (*place.definitions, path)
    known = tree.definitions.get(path.resolve())
    if known is None:
        known = _read_definition_file(path, what, place, tree)
        tree.definitions[path.resolve()] = known
    root, path, shown, displayed = known
    system = root.find("ssd:System", NAMESPACES)
    own = _read_bindings(component, scope, replace(place, fmu=None, component_dir=path.parent))
    inner = _Place(path.parent, shown, displayed, None, definitions)
    _read_system(system, scope, enclosing, inner, tree, after=own)
    connectors = _read_connectors(system, shown, "system")
    for declared in _read_connectors(component, file, "component"):
        if not any(c.name == declared.name for c in connectors):
            raise ConfigurationError(
                f"{source} has no connector '{declared.name}' (the component's are its system's)",
                file=file,
                element=element_name(component),
            )
    return connectors


def _read_system(
    system: etree._Element,
    scope: str,
    enclosing: tuple[ParameterBinding, ...],
    place: _Place,
    tree: _Tree,
    visible: dict[str, str] | None = None,
    after: tuple[ParameterBinding, ...] = (),
) -> None:
    """Read one ssd:System at hierarchical `scope` (its name and a dot; "" for the root) into `tree`.

    `after`: bindings that follow the system's own (those of the component it stands for).

    `visible`: the signal dictionaries of the enclosing systems (a reference looks its dictionary up
    in its own system first, then outwards, SSP 1.0 §5.3.3). A SignalDictionaryReference's connectors
    are the dictionary's entries: every connection to one entry, through any reference, meets there.
    """
    file = place.file
    dictionaries = {**(visible or {}), **_read_dictionaries(system, scope, place, tree)}
    own = _read_bindings(system, scope, place) + after
    tree.bindings.extend(own)
    around = own + enclosing  # the innermost first: a later binding wins, the root's last
    kinds: dict[tuple[str | None, str], tuple[_Node, str | None]] = {}
    owner = scope[:-1]
    for connector in _read_connectors(system, file, "system"):
        node = (owner, connector.name, True)
        tree.connectors[node] = connector
        kinds[(None, connector.name)] = (node, connector.kind)
    names: list[str] = []
    for element in system.findall("ssd:Elements/*", NAMESPACES):
        tag = etree.QName(element).localname
        if etree.QName(element).namespace != SSD_NS or tag not in (
            "Component",
            "System",
            "SignalDictionaryReference",
        ):
            raise ConfigurationError(
                "not an element SSP 1.0 allows in ssd:Elements", file=file, element=element_name(element)
            )
        name = _checked_name(element, file)
        if name in names:
            raise ConfigurationError(
                f"two {'components' if tag == 'Component' else 'elements'} have this name",
                file=file,
                element=element_name(element),
            )
        names.append(name)
        if tag == "Component" and element.get("type") in (SSD_TYPE, SSP_TYPE):
            kinds[(name, "")] = ((name, "", True), None)  # its connectors are all declared
            for connector in _read_definition(element, f"{scope}{name}.", around, place, tree):
                kinds[(name, connector.name)] = ((f"{scope}{name}", connector.name, True), connector.kind)
        elif tag == "Component":
            component = _read_component(element, scope, around, place)
            tree.components.append(component)
            if len(tree.components) > MAX_COMPONENTS:
                raise ConfigurationError(
                    f"more than {MAX_COMPONENTS} components once its nested systems and SSD or SSP "
                    "components are flattened",
                    file=file,
                    element=element_name(element),
                )
            for connector in component.connectors:
                kinds[(name, connector.name)] = ((component.name, connector.name, False), connector.kind)
        elif tag == "SignalDictionaryReference":
            kinds[(name, "")] = ((name, "", True), None)  # its connectors are all declared
            wanted = _required(element, "dictionary", file)
            if wanted not in dictionaries:
                raise ConfigurationError(
                    f"no signal dictionary '{wanted}' in this system or around it",
                    file=file,
                    element=element_name(element),
                )
            for connector in _read_connectors(element, file, "signal dictionary reference"):
                node = (dictionaries[wanted], connector.name, True)
                if node not in tree.entries:
                    raise ConfigurationError(
                        f"signal dictionary '{wanted}' has no entry '{connector.name}'",
                        file=file,
                        element=element_name(element),
                    )
                kinds[(name, connector.name)] = (node, connector.kind)
        else:
            kinds[(name, "")] = ((name, "", True), None)  # its connectors are all declared
            _read_system(element, f"{scope}{name}.", around, place, tree, dictionaries)
            for connector in _read_connectors(element, file, "system"):
                kinds[(name, connector.name)] = ((f"{scope}{name}", connector.name, True), connector.kind)
    for connection in system.findall("ssd:Connections/ssd:Connection", NAMESPACES):
        tree.edges.append(_read_connection(connection, scope, kinds, file))


def _node_name(node: _Node) -> str:
    return f"{node[0]}.{node[1]}" if node[0] else node[1]


def _flattened(tree: _Tree, sources: list[_Node]) -> list[Connection]:
    """The connections from each node of `sources` (component connectors, or system connectors)
    that lead to a component connector: each edge leaving it, followed through the system
    connectors (and dictionary entries) it reaches to every component connector at the end."""
    leaving: dict[_Node, list[_Edge]] = {}
    for edge in tree.edges:
        leaving.setdefault(edge.source, []).append(edge)
    connections: list[Connection] = []

    def follow(first: _Edge, edge: _Edge, via: tuple[Passage, ...]) -> None:
        if not edge.target[2]:
            connections.append(
                Connection(
                    first.source[0],
                    first.source[1],
                    edge.target[0],
                    edge.target[1],
                    first.transformation,
                    first.suppress,
                    first.line,
                    via,
                )
            )
            return
        name = _node_name(edge.target)
        if any(p.connector == name for p in via) or edge.target == first.source:
            return  # a loop of system connectors carries nothing further
        typed = tree.connectors.get(edge.target) or tree.entries.get(edge.target)
        unit = None if typed is None else typed.unit
        for after in leaving.get(edge.target, []):
            follow(
                first, after, (*via, Passage(name, unit, after.transformation, after.suppress, after.line))
            )

    wanted = set(sources)
    for edge in tree.edges:  # in the SSD's order
        if edge.source in wanted:
            follow(edge, edge, ())
    return connections


def _read_default_experiment(root: etree._Element, file: Path) -> DefaultExperiment:
    experiment = root.find("ssd:DefaultExperiment", NAMESPACES)
    if experiment is None:
        return DefaultExperiment()
    step = None
    for algorithm in experiment.iterfind(
        "ssd:Annotations/ssc:Annotation/osp:Algorithm/osp:FixedStepAlgorithm", NAMESPACES
    ):
        step = _float(algorithm, "baseStepSize", file)
    return DefaultExperiment(
        _float(experiment, "startTime", file, 0.0), _float(experiment, "stopTime", file), step
    )


def _merged_units(ssd: tuple[Unit, ...], dictionaries: list[Unit], file: Path) -> tuple[Unit, ...]:
    """The SSD's units and those its signal dictionaries define (one name, one definition)."""
    units = {u.name: u for u in ssd}
    for unit in dictionaries:
        if units.setdefault(unit.name, unit) != unit:
            raise ConfigurationError(
                f"unit '{unit.name}' is defined twice, differently (SSDs or signal dictionaries)",
                file=file,
            )
    return tuple(units.values())


def read_ssd(path: Path, archive: Path | None = None) -> System:
    """Read one SystemStructure.ssd; URIs resolve against its folder.

    Nested systems are flattened: their components get hierarchical names (`Sub.Engine`), their
    connections are followed through the systems' connectors (`Connection.via`), and bindings on
    systems reach the components below them (`Component.parameter_bindings`).
    `archive` is the .ssp the folder was unpacked from: messages then name `archive.ssp!entry`.
    """
    path = Path(path)
    shown = System("", path, (), (), archive=archive)
    file = Path(shown.display(path))
    root = parse_xml(path, file)
    if root.tag != _q("ssd", "SystemStructureDescription"):
        raise ConfigurationError(
            f"expected ssd:SystemStructureDescription, found {element_name(root)}", file=file
        )
    system = root.find("ssd:System", NAMESPACES)
    if system is None:
        raise ConfigurationError("ssd:System is missing", file=file)
    tree = _Tree()
    try:  # an SSP component's folder goes at once if reading fails in it (any other: at exit at the latest)
        _read_system(system, "", (), _Place(path.parent, file, shown, definitions=(path,)), tree)
    except BaseException:
        for folder in tree.private_folders:
            remove_private_folder(folder)
        raise
    names = [c.name for c in tree.components]
    duplicate = _second_of_a_name(tree.components, names)
    if duplicate is not None:
        raise ConfigurationError(
            "two components have this hierarchical name",
            file=file,
            element=f"ssd:Component '{duplicate.name}' (line {duplicate.line})",
        )
    return System(
        name=root.get("name", path.stem),
        ssd_path=path,
        components=tuple(tree.components),
        connections=tuple(_flattened(tree, [e.source for e in tree.edges if not e.source[2]])),
        units=_merged_units(_read_units(root.find("ssd:Units", NAMESPACES), file), tree.units, file),
        default_experiment=_read_default_experiment(root, file),
        archive=archive,
        bindings=tuple(tree.bindings),
        dictionary_files=tuple(tree.dictionary_files),
        definition_files=tuple(tree.definition_files),
        private_folders=tuple(tree.private_folders),
        enumerations=_read_enumerations(root.find("ssd:Enumerations", NAMESPACES), file)
        + tuple(tree.enumerations),
        system_connectors=tuple(
            SystemConnector(_node_name(n), c, tuple(_flattened(tree, [n])))
            for n, c in tree.connectors.items()
        ),
    )


# -- archives and folders ------------------------------------------------------------------------
class KeptArchive:
    """The folder of the last archive opened with it, kept for the next open of the same unchanged
    file (`file_identity`): a branching campaign's flights fly one private copy of the archive
    (master/kept.py). Owned by a `vtol_cosim.Session`; `close` removes the folder."""

    def __init__(self) -> None:
        self._kept: tuple[tuple, Path] | None = None  # (the archive file's identity, where it is unpacked)

    @property
    def folder(self) -> Path | None:
        """Where the kept archive is unpacked, if one is kept."""
        return None if self._kept is None else self._kept[1]

    def unpacked(self, path: Path) -> Path:
        """The private folder `path` is unpacked in: the kept one if it is of the same unchanged
        file, else a new one (the one kept before is removed)."""
        identity = file_identity(path)
        if self._kept is not None and self._kept[0] == identity:
            return self._kept[1]
        self.close()
        folder = new_private_folder("vtol_ssp_")
        try:
            extract_archive(path, folder)
        except BaseException:
            remove_private_folder(folder)
            raise
        self._kept = (identity, folder)
        return folder

    def close(self) -> None:
        """Remove the kept folder, if any."""
        kept, self._kept = self._kept, None
        if kept is not None:
            remove_private_folder(kept[1])


@contextmanager
def _unpacked(path: Path, keep: KeptArchive | None) -> Iterator[Path]:
    """The folder archive `path` is unpacked in: kept (`KeptArchive`) or private to the block."""
    if keep is not None:
        yield keep.unpacked(path)
        return
    with private_folder("vtol_ssp_") as folder:
        extract_archive(path, folder)
        yield folder


@contextmanager
def open_system(path: str | Path, keep: KeptArchive | None = None) -> Iterator[System]:
    """The `System` of an .ssp archive, an unpacked folder or an .ssd, while the context lasts.

    An archive is unpacked into a private temporary folder, removed when the context ends
    (on errors and Ctrl-C too). `keep`: the folder stays in it for the next open with it of the
    same unchanged archive (a branching campaign's flights, which fly one private copy of the
    archive, master/kept.py); it goes when another archive is kept, and when `keep` is closed.
    """
    path = Path(path)
    try:
        mode = path.stat().st_mode
    except (OSError, ValueError) as error:
        raise ConfigurationError(
            f"no such file or folder ({getattr(error, 'strerror', None) or error})", file=path
        ) from None
    if not (stat.S_ISDIR(mode) or stat.S_ISREG(mode)):
        raise ConfigurationError("neither a file nor a folder", file=path)
    if stat.S_ISDIR(mode):
        ssd = path / SSD_NAME
        if not ssd.is_file():
            raise ConfigurationError(f"folder has no {SSD_NAME}", file=path)
        with _cleaned(read_ssd(ssd)) as system:
            yield system
    elif path.suffix.lower() == ".ssp" or zipfile.is_zipfile(path):
        with _unpacked(path, keep) as folder:
            if not (folder / SSD_NAME).is_file():
                raise ConfigurationError(f"archive has no {SSD_NAME} at its root", file=path)
            with _cleaned(read_ssd(folder / SSD_NAME, archive=path)) as system:
                yield system
    else:
        with _cleaned(read_ssd(path)) as system:
            yield system


@contextmanager
def _cleaned(system: System) -> Iterator[System]:
    """`system` while the block lasts; then the folders its SSP components were unpacked in go."""
    try:
        yield system
    finally:
        for folder in system.private_folders:
            remove_private_folder(folder)
