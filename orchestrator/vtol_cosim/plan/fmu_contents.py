"""Checks of what the FMU files hold beyond their modelDescription, made before any is loaded.

- Python modules: pythonfmu runs every FMU's Python code in one interpreter per process, and a
  module is imported once per name (`sys.modules`): of two FMUs that bundle a module of the
  same name with different contents (their own `airframe.py`), the second silently runs the
  first one's code. Such a pair is refused, naming both FMUs and the module, also when the first
  was loaded by an earlier run of the same process; identical copies (every FMU of this project
  bundles the same vtol_physics, vtol_fmi and pythonfmu) are fine.
- GUID: FMI 2.0 leaves it to fmi2Instantiate to check that the modelDescription belongs to the
  binary; binaries built from generated C code hold their GUID as a string. A binary that holds
  GUIDs, none of them the modelDescription's, belongs to another build: refused. A binary with
  no GUID in it cannot be checked here; pythonfmu's (one generic binary that checks nothing) is
  not searched. When fmi2Instantiate refuses, the error line quotes what the FMU logged.
- Variable steps: an FMU whose CoSimulation lacks canHandleVariableCommunicationStepSize="true"
  must get the same step every time (FMI 2.0, 4.3.1); a shortened last step (a stop time that is
  not a whole number of steps) or a step split at an event time would break that: refused,
  naming the component and the shortened step (fmpy's simulate_fmu would send it silently).
- Once per process: a second instance of an FMU with canBeInstantiatedOnlyOncePerProcess="true"
  would share the master's process with the first: refused in `validate` and `run` alike.
"""

from __future__ import annotations

import hashlib
import re
from collections import defaultdict
from collections.abc import Callable
from dataclasses import replace
from functools import lru_cache
from pathlib import Path, PurePosixPath
from typing import TYPE_CHECKING

from fmpy import platform, platform_tuple, sharedLibraryExtension

from vtol_cosim.errors import Problem, ValidationError
from vtol_cosim.plan.model_description import FmuInfo
from vtol_cosim.plan.resolve import Plan
from vtol_cosim.ssp.archive import open_zip, read_entry
from vtol_cosim.ssp.xmlsafe import MAX_XML_BYTES, parse_xml_bytes

if TYPE_CHECKING:
    from vtol_cosim.master.execution import TimeGrid

_GUID = re.compile(rb"[0-9a-fA-F]{8}-[0-9a-fA-F]{4}-[0-9a-fA-F]{4}-[0-9a-fA-F]{4}-[0-9a-fA-F]{12}")
_MODULE_SUFFIXES = (".py", ".pyc", ".so", ".pyd")
MAX_BINARY_BYTES = 512 * 2**20


def _identity(path: Path) -> tuple[str, int, int]:
    info = path.stat()
    return (str(path.resolve()), info.st_size, info.st_mtime_ns)


@lru_cache(maxsize=64)
def _python_modules(identity: tuple[str, int, int]) -> dict[str, str]:
    """Top-level Python modules and packages under resources/ -> a digest of their files' names,
    sizes and CRC-32s (from the zip directory: nothing is decompressed; two different files of
    one name that agree in size and CRC would pass, which no accidental clash does)."""
    path = Path(identity[0])
    parts: dict[str, list[str]] = defaultdict(list)
    with open_zip(path, "FMU") as zf:
        for info in zf.infolist():
            name = PurePosixPath(info.filename)
            if info.is_dir() or len(name.parts) < 2 or name.parts[0] != "resources":
                continue
            inside = name.parts[1:]
            if name.suffix not in _MODULE_SUFFIXES:
                continue
            module = inside[0].split(".")[0] if len(inside) == 1 else inside[0]
            parts[module].append(f"{PurePosixPath(*inside)} {info.file_size} {info.CRC}")
    return {name: hashlib.sha256("\n".join(sorted(f)).encode()).hexdigest() for name, f in parts.items()}


# module -> (component, FMU file, digest) of the pythonfmu FMUs that runs of this process loaded:
# their modules stay in sys.modules, so a later run's FMU with another module of a name clashes too.
# The process's, not a session's (session.py): sys.modules is the interpreter's, and a record per
# session would let two sessions silently run each other's module of one name
_loaded: dict[str, tuple[str, Path, str]] = {}


def _python_fmus(infos: dict[str, FmuInfo]) -> list[tuple[str, FmuInfo]]:
    return [(c, i) for c, i in infos.items() if (i.description.generationTool or "").startswith("PythonFMU")]


def python_module_problems(infos: dict[str, FmuInfo], earlier: bool = False) -> list[Problem]:
    """Pairs of Python FMUs that bundle different modules of one name (components by name);
    `earlier`: also against the modules that earlier runs of this process loaded."""
    owner = dict(_loaded) if earlier else {}
    problems = []
    for component, info in _python_fmus(infos):
        for module, digest in sorted(_python_modules(_identity(info.path)).items()):
            first = owner.setdefault(module, (component, info.path, digest))
            if first[2] == digest:
                continue
            if module in _loaded and first == _loaded[module]:
                text = (
                    f"{info.path.name} (component {component}) bundles another Python module '{module}' "
                    f"than {first[1].name} (component {first[0]}), loaded by an earlier run of this "
                    "process: it would run that one; run it in a process of its own"
                )
            else:
                text = (
                    f"{first[1].name} (component {first[0]}) and {info.path.name} (component {component}) "
                    f"bundle different Python modules '{module}': in one process the second would run "
                    "the first one's; rename one of them"
                )
            problems.append(Problem(text, str(info.path)))
    return problems


def remember_modules(infos: dict[str, FmuInfo]) -> None:
    """Note the modules of the Python FMUs a run of this process is about to load."""
    for component, info in _python_fmus(infos):
        for module, digest in _python_modules(_identity(info.path)).items():
            _loaded.setdefault(module, (component, info.path, digest))


@lru_cache(maxsize=64)
def _binary_guids(identity: tuple[str, int, int], model_identifier: str, version: str) -> frozenset[str]:
    path = Path(identity[0])
    with open_zip(path, "FMU") as zf:
        folder = platform_tuple if version == "3.0" else platform  # FMI 3.0 names the folder x86_64-linux
        binary = f"binaries/{folder}/{model_identifier}{sharedLibraryExtension}"
        data = read_entry(zf, binary, path, MAX_BINARY_BYTES)
    return frozenset(g.decode("ascii").lower() for g in _GUID.findall(data))


def guid_problems(infos: dict[str, FmuInfo]) -> list[Problem]:
    """FMUs whose binary holds GUIDs but not the one of their modelDescription."""
    problems = []
    for info in {i.path: i for i in infos.values()}.values():
        if (info.description.generationTool or "").startswith("PythonFMU"):
            continue  # pythonfmu's binary is the same for every FMU and checks no GUID
        guids = _binary_guids(_identity(info.path), info.model_identifier, info.fmi_version)
        description = info.description
        token = description.instantiationToken if info.fmi_version == "3.0" else description.guid
        if guids and (token or "").strip().strip("{}").lower() not in guids:
            problems.append(
                Problem(
                    f"the modelDescription's {'instantiationToken' if info.fmi_version == '3.0' else 'guid'} "
                    f"{token!r} is none of the "
                    f"{len(guids)} GUIDs its binary holds: the binary is of another build of the FMU",
                    f"{info.path}!modelDescription.xml",
                )
            )
    return problems


def once_per_process_problems(infos: dict[str, FmuInfo]) -> list[Problem]:
    """Components instantiating an FMU (by model identifier) that canBeInstantiatedOnlyOncePerProcess
    a second time: the master's process would hold two instances of it (FMI 2.0 §4.3.1), refused."""
    problems = []
    first: dict[str, str] = {}
    for name, info in infos.items():
        once = bool(getattr(info.description.coSimulation, "canBeInstantiatedOnlyOncePerProcess", False))
        if not once:
            continue
        if info.model_identifier in first:
            problems.append(
                Problem(
                    f'{name}: {info.path.name} has canBeInstantiatedOnlyOncePerProcess="true" and '
                    f"{first[info.model_identifier]} instantiates it already (the FMUs share one process)",
                    f"{info.path}!modelDescription.xml",
                )
            )
        else:
            first[info.model_identifier] = name
    return problems


def variable_step_problems(plan: Plan, grid: TimeGrid) -> list[Problem]:
    """Components that cannot take a shortened step, if this grid would send them one (steps that
    differ from the step size by float rounding only, 1e-6 of it, are the same step). The master is
    imported here, not with the module: `validate` needs none of it."""
    from vtol_cosim.master.execution import event_points

    last = grid.stop - (grid.start + (grid.steps - 1) * grid.step)
    shortened = []
    if abs(last - grid.step) > 1e-6 * grid.step:
        steps = f"{(grid.stop - grid.start) / grid.step:.6g} steps of {grid.step:g} s"
        shortened.append(f"the stop time {grid.stop:g} s is {steps}, the last shorter")
    shortened += [f"a step is split at the event time {t:g} s" for t in event_points(plan, grid)]
    if not shortened:
        return []
    return [
        Problem(
            f"{c.info.path.name} cannot handle variable communication step sizes "
            f"(canHandleVariableCommunicationStepSize is not true), but {shortened[0]}: "
            "choose a stop time and step that give whole steps",
            element=f"ssd:Component '{c.name}'",
        )
        for c in plan.components
        if c.interface == "CoSimulation" and not handles_variable_steps(c.info)
    ]


@lru_cache(maxsize=64)
def _fmi1_variable_steps(identity: tuple[str, int, int]) -> bool:
    """FMI 1.0 keeps the capability in Implementation/CoSimulation_*/Capabilities (fmpy reads it not)."""
    path = Path(identity[0])
    with open_zip(path, "FMU") as zf:
        xml = read_entry(zf, "modelDescription.xml", path, MAX_XML_BYTES)
    capabilities = parse_xml_bytes(xml, f"{path}!modelDescription.xml").find("Implementation/*/Capabilities")
    return capabilities is not None and capabilities.get("canHandleVariableCommunicationStepSize") in (
        "true",
        "1",
    )


def handles_variable_steps(info: FmuInfo) -> bool:
    """canHandleVariableCommunicationStepSize="true" in the FMU's modelDescription (default false)."""
    if info.fmi_version == "1.0":
        return _fmi1_variable_steps(_identity(info.path))
    return bool(info.description.coSimulation.canHandleVariableCommunicationStepSize)


def content_problems(
    infos: dict[str, FmuInfo], display: Callable[[str], str] = str, earlier: bool = False
) -> list[Problem]:
    """Everything above that needs no time grid (what `validate` reports); `display` shows the
    files of an unpacked archive under the archive's name (System.display)."""
    found = python_module_problems(infos, earlier) + guid_problems(infos) + once_per_process_problems(infos)
    return [replace(p, file=None if p.file is None else display(p.file)) for p in found]


def check_fmu_contents(plan: Plan, grid: TimeGrid) -> None:
    """ValidationError listing every problem above (modules also against earlier runs of this
    process), if there is any; else the run's modules are remembered."""
    infos = {c.name: c.info for c in plan.components}
    problems = content_problems(infos, plan.system.display, earlier=True) + variable_step_problems(plan, grid)
    if problems:
        raise ValidationError(problems)
    remember_modules(infos)
