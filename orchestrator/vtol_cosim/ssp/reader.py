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
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from urllib.parse import unquote, urlparse

from lxml import etree

from vtol_cosim.errors import ConfigurationError
from vtol_cosim.ssp import ssp2
from vtol_cosim.ssp.archive import (
    extract_archive,
    file_identity,
    new_private_folder,
    private_folder,
    remove_private_folder,
)
from vtol_cosim.ssp.xmlsafe import parse_xml

__all__ = ["element_name", "extract_archive", "open_system", "parse_xml", "read_ssd", "read_ssv"]

SSD_NS = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC_NS = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV_NS = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
OSP_NS = "http://opensimulationplatform.com/SSP/OSPAnnotations"
VC_NS = "https://github.com/vtol-cosim/ssp-annotations"
OSP_ANNOTATION = "com.opensimulationplatform"
VC_ANNOTATION = "org.vtol-cosim"
NAMESPACES = {"ssd": SSD_NS, "ssc": SSC_NS, "ssv": SSV_NS, "osp": OSP_NS, "vc": VC_NS}
SSD_NAME = "SystemStructure.ssd"
BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
TYPE_NAMES = ("Real", "Integer", "Boolean", "String")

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
    """A component's connector: `kind` input/output/parameter/calculatedParameter, its type and unit."""

    name: str
    kind: str
    type_name: str
    unit: str | None = None
    line: int | None = field(default=None, compare=False)
    dimensions: tuple[int | None, ...] = ()  # SSP 2.0 array connector: sizes (None: the FMU's)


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
class ParameterBinding:
    """A parameter set bound to a component; `prefix` is stripped from the names it holds.

    `place` names where the values come from (the .ssv file, or the SSD for an inline set), for errors;
    `source` is the .ssv file (None for an inline set).
    """

    name: str
    values: tuple[ParameterValue, ...]
    prefix: str = ""
    place: str = ""
    units: tuple[Unit, ...] = ()
    source: Path | None = None


@dataclass(frozen=True)
class Component:
    """An FMU component: its name, FMU file, connectors, parameter bindings and event-time parameters.

    `event_parameters` (a vtol-cosim annotation) names the parameters whose values are time events of
    the component: the master places a communication point exactly on each. `step_cost` (another)
    is what one communication step of the component costs, in microseconds on the machine it was
    measured on: only the ratios matter, for an algorithm that shares the components between cores.
    """

    name: str
    source: str
    fmu_path: Path
    connectors: tuple[Connector, ...] = ()
    parameter_bindings: tuple[ParameterBinding, ...] = ()
    event_parameters: tuple[str, ...] = ()
    step_cost: float | None = None
    line: int | None = field(default=None, compare=False)
    implementation: str = "any"  # ssd:Component's implementation: any, CoSimulation, ModelExchange (issue 25)

    def connector(self, name: str) -> Connector | None:
        return next((c for c in self.connectors if c.name == name), None)


@dataclass(frozen=True)
class LinearTransformation:
    """end = factor * start + offset, in the connectors' units (it replaces unit conversion)."""

    factor: float = 1.0
    offset: float = 0.0


@dataclass(frozen=True)
class Connection:
    """A signal from an output connector to an input connector."""

    start_element: str
    start_connector: str
    end_element: str
    end_connector: str
    transformation: LinearTransformation | None = None
    suppress_unit_conversion: bool = False
    line: int | None = field(default=None, compare=False)

    @property
    def start(self) -> str:
        return f"{self.start_element}.{self.start_connector}"

    @property
    def end(self) -> str:
        return f"{self.end_element}.{self.end_connector}"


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

    def display(self, text: str | Path) -> str:
        """A path (or a message) with the private extraction folder shown as `archive.ssp!`."""
        if self.archive is None:
            return str(text)
        return str(text).replace(f"{self.ssd_path.parent}/", f"{self.archive}!")

    def component(self, name: str) -> Component | None:
        return next((c for c in self.components if c.name == name), None)

    def unit(self, name: str) -> Unit | None:
        return next((u for u in self.units if u.name == name), None)


# -- elements and attributes ------------------------------------------------------------------
_DOUBLE = re.compile(r"[+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?", re.ASCII)
_INT = re.compile(r"[+-]?\d{1,10}", re.ASCII)
_UNSAFE_NAME = re.compile(r"[/\\\x00-\x1f\x7f]")
INT32 = (-(2**31), 2**31 - 1)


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
def _second_of_a_name(elements: list[etree._Element], names: list[str]) -> etree._Element | None:
    """The first element whose name an earlier one already has (None if every name is unique)."""
    return next((e for k, (e, name) in enumerate(zip(elements, names)) if name in names[:k]), None)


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


def _parameter_value(parameter: etree._Element, file: Path) -> ParameterValue:
    name = _required(parameter, "name", file)
    line = parameter.sourceline
    ssp2_value = ssp2.parameter_value(parameter, file)  # FMI 3.0 types, array values (SSP 2.0)
    if ssp2_value is not None:
        kind, values, unit = ssp2_value
        return ParameterValue(name, kind, values[0], unit, line, values if len(values) > 1 else ())
    typed_values = [parameter.find(f"ssv:{t}", NAMESPACES) for t in TYPE_NAMES]
    given = [(t, v) for t, v in zip(TYPE_NAMES, typed_values) if v is not None]
    if len(given) != 1:
        raise ConfigurationError(
            "needs exactly one ssv:Real, ssv:Integer, ssv:Boolean or ssv:String value",
            file=file,
            element=element_name(parameter),
        )
    type_name, typed = given[0]
    if typed.get("value") is None:
        raise ConfigurationError("attribute 'value' is missing", file=file, element=element_name(typed))
    if type_name == "Real":
        return ParameterValue(name, type_name, _float(typed, "value", file), typed.get("unit"), line)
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


def _read_bindings(
    component: etree._Element, base_dir: Path, file: Path, shown: System
) -> tuple[ParameterBinding, ...]:
    bindings = []
    container = component.find("ssd:ParameterBindings", NAMESPACES)
    for binding in [] if container is None else container.findall("ssd:ParameterBinding", NAMESPACES):
        if binding.find("ssd:ParameterMapping", NAMESPACES) is not None:
            raise ConfigurationError(
                "ssd:ParameterMapping (.ssm) is not supported: give the values under their FMU names",
                file=file,
                element=element_name(binding),
            )
        prefix = binding.get("prefix", "")
        source = binding.get("source")
        inline = binding.find("ssd:ParameterValues", NAMESPACES)
        if source is not None:
            path = _resolve_uri(source, base_dir, file, binding, shown.archive is not None)
            if not is_file(path):
                raise ConfigurationError(
                    f"parameter set {source!r} not found", file=file, element=element_name(binding)
                )
            shown_path = Path(shown.display(path))
            name, values, units = read_parameter_set(parse_xml(path, shown_path), shown_path)
            bindings.append(ParameterBinding(name, values, prefix, str(path), units, path))
        elif inline is not None and len(inline):
            name, values, units = read_parameter_set(inline[0], file)
            bindings.append(ParameterBinding(name, values, prefix, f"{file}: {element_name(binding)}", units))
        else:
            raise ConfigurationError(
                "neither a source nor inline ssd:ParameterValues", file=file, element=element_name(binding)
            )
    return tuple(bindings)


def _read_connector(connector: etree._Element, file: Path) -> Connector:
    name = _required(connector, "name", file)
    kind = _required(connector, "kind", file)
    ssp2_type = ssp2.connector_type(connector, file)  # FMI 3.0 types, arrays (SSP 2.0)
    if ssp2_type is not None:
        type_name, unit, dimensions = ssp2_type
        return Connector(name, kind, type_name, unit, connector.sourceline, dimensions)
    for type_name in TYPE_NAMES:
        typed = connector.find(f"ssc:{type_name}", NAMESPACES)
        if typed is not None:
            unit = typed.get("unit") if type_name == "Real" else None
            return Connector(name, kind, type_name, unit, connector.sourceline)
    raise ConfigurationError(
        "connector has no type (ssc:Real, ssc:Integer, ssc:Boolean or ssc:String)",
        file=file,
        element=element_name(connector),
    )


def _vc_annotation(element: etree._Element, tag: str) -> etree._Element | None:
    """The element `vc:<tag>` of the component's vtol-cosim annotation, if it has one."""
    for annotation in element.findall("ssd:Annotations/ssc:Annotation", NAMESPACES):
        if annotation.get("type") == VC_ANNOTATION:
            found = annotation.find(f"{{{VC_NS}}}{tag}")
            if found is not None:
                return found
    return None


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


def _read_component(component: etree._Element, base_dir: Path, file: Path, shown: System) -> Component:
    name = _required(component, "name", file)
    if _UNSAFE_NAME.search(name) or name.strip() in (".", ".."):
        raise ConfigurationError(
            "a component name may not hold '/', '\\', control characters or be '.' or '..'",
            file=file,
            element=element_name(component),
        )
    source = _required(component, "source", file)
    kind = component.get("type", "application/x-fmu-sharedlibrary")
    if kind != "application/x-fmu-sharedlibrary":
        raise ConfigurationError(
            f"component type {kind!r} is not supported (only FMUs)",
            file=file,
            element=element_name(component),
        )
    container = component.find("ssd:Connectors", NAMESPACES)
    elements = [] if container is None else container.findall("ssd:Connector", NAMESPACES)
    connectors = tuple(_read_connector(c, file) for c in elements)
    duplicate = _second_of_a_name(elements, [c.name for c in connectors])
    if duplicate is not None:
        raise ConfigurationError(
            "two connectors of the component have this name", file=file, element=element_name(duplicate)
        )
    events = _vc_annotation(component, "EventTimes")
    event_parameters = () if events is None else tuple((events.get("parameters") or "").split())
    return Component(
        name=name,
        source=source,
        fmu_path=_resolve_uri(source, base_dir, file, component, shown.archive is not None),
        connectors=connectors,
        parameter_bindings=_read_bindings(component, base_dir, file, shown),
        event_parameters=event_parameters,
        step_cost=_step_cost(component, file),
        line=component.sourceline,
        implementation=component.get("implementation", "any"),  # chosen in plan/model_description.py
    )


def _read_connection(connection: etree._Element, file: Path) -> Connection:
    for end in ("startElement", "endElement"):
        if connection.get(end) is None:
            raise ConfigurationError(
                f"no {end}: connections to the system's own connectors are not supported",
                file=file,
                element=element_name(connection),
            )
    linear = connection.find("ssc:LinearTransformation", NAMESPACES)
    transformation = (
        None
        if linear is None
        else LinearTransformation(_float(linear, "factor", file, 1.0), _float(linear, "offset", file, 0.0))
    )
    for other in (
        "BooleanMappingTransformation",
        "IntegerMappingTransformation",
        "EnumerationMappingTransformation",
    ):
        if connection.find(f"ssc:{other}", NAMESPACES) is not None:
            raise ConfigurationError(
                f"ssc:{other} is not supported", file=file, element=element_name(connection)
            )
    return Connection(
        _required(connection, "startElement", file),
        _required(connection, "startConnector", file),
        _required(connection, "endElement", file),
        _required(connection, "endConnector", file),
        transformation,
        _boolean(connection, "suppressUnitConversion", file, False),
        connection.sourceline,
    )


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


def read_ssd(path: Path, archive: Path | None = None) -> System:
    """Read one SystemStructure.ssd; URIs resolve against its folder.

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
    if system.find("ssd:Elements/ssd:System", NAMESPACES) is not None:
        raise ConfigurationError("nested systems are not supported", file=file)
    elements = system.findall("ssd:Elements/ssd:Component", NAMESPACES)
    components = tuple(_read_component(c, path.parent, file, shown) for c in elements)
    names = [c.name for c in components]
    duplicate = next((c for k, c in enumerate(components) if c.name in names[:k]), None)
    if duplicate is not None:
        raise ConfigurationError(
            "two components have this name",
            file=file,
            element=f"ssd:Component '{duplicate.name}' (line {duplicate.line})",
        )
    return System(
        name=root.get("name", path.stem),
        ssd_path=path,
        components=components,
        connections=tuple(
            _read_connection(c, file) for c in system.findall("ssd:Connections/ssd:Connection", NAMESPACES)
        ),
        units=_read_units(root.find("ssd:Units", NAMESPACES), file),
        default_experiment=_read_default_experiment(root, file),
        archive=archive,
    )


# -- archives and folders ------------------------------------------------------------------------
_kept_archive: list[tuple[tuple, Path]] = []  # (the archive file's identity, where it is unpacked)


def _kept_unpacked(path: Path) -> Path:
    """The private folder `path` is unpacked in, kept from the last `open_system(..., keep=True)` of
    the same unchanged file (`file_identity`); any other is removed."""
    identity = file_identity(path)
    if _kept_archive and _kept_archive[0][0] == identity:
        return _kept_archive[0][1]
    while _kept_archive:
        remove_private_folder(_kept_archive.pop()[1])
    folder = new_private_folder("vtol_ssp_")
    try:
        extract_archive(path, folder)
    except BaseException:
        remove_private_folder(folder)
        raise
    _kept_archive.append((identity, folder))
    return folder


@contextmanager
def _unpacked(path: Path, keep: bool) -> Iterator[Path]:
    """The folder archive `path` is unpacked in: kept (`_kept_unpacked`) or private to the block."""
    if keep:
        yield _kept_unpacked(path)
        return
    with private_folder("vtol_ssp_") as folder:
        extract_archive(path, folder)
        yield folder


@contextmanager
def open_system(path: str | Path, keep: bool = False) -> Iterator[System]:
    """The `System` of an .ssp archive, an unpacked folder or an .ssd, while the context lasts.

    An archive is unpacked into a private temporary folder, removed when the context ends
    (on errors and Ctrl-C too). `keep`: the folder stays for the next `keep` open of the same
    unchanged archive in this process (a branching campaign's flights, which fly one private copy
    of the archive, master/kept.py); it goes when another archive is kept, and at exit.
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
        yield read_ssd(ssd)
    elif path.suffix.lower() == ".ssp" or zipfile.is_zipfile(path):
        with _unpacked(path, keep) as folder:
            if not (folder / SSD_NAME).is_file():
                raise ConfigurationError(f"archive has no {SSD_NAME} at its root", file=path)
            yield read_ssd(folder / SSD_NAME, archive=path)
    else:
        yield read_ssd(path)
