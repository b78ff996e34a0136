"""Each component's contract, generated from the SSD and our own FMU's modelDescription (never kept by hand).

A contract is what the system asks of whatever FMU fills a component: the connectors the SSD
declares (wired ones required, the rest recorded when present) with their causality, type, unit,
frame, sign convention and what feeds them when; the parameters (which scenarios bind which);
the event-time parameters; and the timing the master gives it. `docs/components.md` and
`vtol-cosim contract NAME --json` are both written from `contracts()`.
"""

from __future__ import annotations

import re
from dataclasses import asdict, dataclass
from pathlib import Path

from vtol_cosim.master.algorithms import gauss_seidel_order
from vtol_cosim.plan.model_description import FmuInfo, read_fmu_info
from vtol_cosim.ssp.reader import Component, System, parse_xml, read_ssd

_FRAMES = (  # (what a description says, the frame it names)
    ("Euler", "ZYX Euler angles (Eq. 1), body to inertial"),
    ("ZYX", "ZYX Euler angles (Eq. 1), body to inertial"),
    ("d(psi", "rate of the ZYX Euler yaw (Eq. 1)"),
    ("body", "body: x forward, y left, z up"),
    ("wind axes", "wind axes: u along the mean wind, v across, w up"),
    ("inertial", "inertial: x, y horizontal, z up"),
)
_SIGNS = re.compile(
    r"z up|positive \w+|counter-clockwise|clockwise|against the spin|along [\w ]*[+-]\w+|"
    r"minus the product of inertia|\(-pi, pi\]|\[-pi/2, pi/2\]|unwrapped|never below 0|"
    r"sign of omega ignored|from inertial \+x towards \+y|wrapped or not",
)


@dataclass(frozen=True)
class Port:
    """An input or output connector of the component."""

    name: str
    causality: str
    type: str
    unit: str | None
    wired: tuple[str, ...]  # the other ends ("Plant.z"); empty: recorded only
    frame: str
    sign: str
    description: str
    start: str | None
    timing: str  # inputs: which value of the other end it reads under each algorithm


@dataclass(frozen=True)
class Parameter:
    """A parameter of our FMU: its default, and the scenarios whose parameter sets bind it."""

    name: str
    type: str
    unit: str | None
    default: str | None
    variability: str
    bound_by: tuple[str, ...]
    description: str


@dataclass(frozen=True)
class Contract:
    """What any FMU in this component's place must offer, and how the system drives it."""

    component: str
    role: str  # the SSD's description
    model: str  # our FMU's description
    inputs: tuple[Port, ...]
    outputs: tuple[Port, ...]
    parameters: tuple[Parameter, ...]
    event_parameters: tuple[str, ...]
    timing: tuple[str, ...]

    def required(self) -> tuple[Port, ...]:
        """The connectors the system wires: a replacement must have each."""
        return tuple(p for p in (*self.inputs, *self.outputs) if p.wired)

    def to_json(self) -> dict:
        return asdict(self)


def frame_of(text: str) -> str:
    """The frame a variable's description names (the first that matches), or ""."""
    return next((frame for key, frame in _FRAMES if key in text), "")


def sign_of(text: str) -> str:
    """The sign conventions a description states, joined ("z up; counter-clockwise")."""
    found = dict.fromkeys(m.group() for m in _SIGNS.finditer(text))
    return "; ".join(found)


def _input_timing(system: System, component: str, sources: list[str]) -> str:
    """Which value of its source an input reads for the step from t to t + h, under each algorithm."""
    if not sources:
        return ""
    order = [system.components[k].name for k in gauss_seidel_order(system)]
    source = sources[0].split(".")[0]
    if order.index(source) < order.index(component):
        return f"jacobi: at t; gauss-seidel: at t + h ({source} steps first)"
    return f"jacobi and gauss-seidel: at t, the same communication point ({source} steps after)"


def _ports(system: System, component: Component, info: FmuInfo, kind: str) -> tuple[Port, ...]:
    ports = []
    for connector in component.connectors:
        if connector.kind != kind:
            continue
        if kind == "input":
            peers = [c.start for c in system.connections if c.end == f"{component.name}.{connector.name}"]
        else:
            peers = [c.end for c in system.connections if c.start == f"{component.name}.{connector.name}"]
        variable = info.variables.get(connector.name)
        text = "" if variable is None or variable.description is None else variable.description
        unit = info.unit_of(variable) if variable is not None else None
        ports.append(
            Port(
                name=connector.name,
                causality=kind,
                type=connector.type_name or (info.variable_type(variable) if variable is not None else ""),
                unit=connector.unit or (unit.name if unit is not None else None),
                wired=tuple(peers),
                frame=frame_of(text),
                sign=sign_of(text),
                description=text,
                start=None if variable is None else variable.start,
                timing=_input_timing(system, component.name, peers) if kind == "input" else "",
            )
        )
    return tuple(ports)


def _parameters(info: FmuInfo, bound: dict[str, list[str]]) -> tuple[Parameter, ...]:
    parameters = []
    for variable in info.by_causality("parameter"):
        unit = info.unit_of(variable)
        parameters.append(
            Parameter(
                name=variable.name,
                type=info.variable_type(variable),
                unit=None if unit is None else unit.name,
                default=variable.start,
                variability=variable.variability,
                bound_by=tuple(bound.get(variable.name, [])),
                description=variable.description or "",
            )
        )
    return tuple(parameters)


def _timing(system: System, component: Component, info: FmuInfo, step: float | None) -> tuple[str, ...]:
    """The component-level timing assumptions, from the SSD and the modelDescription."""
    co_simulation = info.description.coSimulation
    feedthrough = sorted(
        {o.variable.name for o in info.description.outputs if o.dependencies},
    )
    notes = [
        f"communication step {step:g} s by default (the SSD's osp:FixedStepAlgorithm), any step "
        "given with --step"
        if step is not None
        else "communication step from --step",
        "inputs are set before the step from t to t + h and held over it (zero-order hold); the "
        "outputs read at t + h are the step's result",
        "no direct feedthrough: the outputs at t do not depend on the inputs at t"
        if not feedthrough
        else f"direct feedthrough declared for {', '.join(feedthrough)}",
        "the step size may vary (adaptive algorithm, event times): canHandleVariableCommunicationStepSize"
        if co_simulation.canHandleVariableCommunicationStepSize
        else "fixed step only",
    ]
    if co_simulation.canGetAndSetFMUstate:
        notes.append("checkpoints and branching campaigns need canGetAndSetFMUstate (ours has it)")
    if component.event_parameters:
        notes.append(
            "a communication point is placed exactly on the time each of "
            f"{', '.join(component.event_parameters)} gives (vc:EventTimes)"
        )
    return tuple(notes)


def scenario_bindings(scenario_dir: Path, component: str) -> dict[str, list[str]]:
    """Parameter name -> the scenarios whose `<component>.ssv` binds it."""
    bound: dict[str, list[str]] = {}
    for ssv in sorted(scenario_dir.glob(f"*/{component}.ssv")):
        for parameter in parse_xml(ssv).iter("{*}Parameter"):
            bound.setdefault(parameter.get("name", ""), []).append(ssv.parent.name)
    return bound


def contract_of(system: System, name: str, info: FmuInfo, scenario_dir: Path | None = None) -> Contract:
    """The contract of component `name` of `system`, whose FMU (ours) `info` describes."""
    component = system.component(name)
    if component is None:
        raise KeyError(name)
    bound = scenario_bindings(scenario_dir, name) if scenario_dir is not None else {}
    root = parse_xml(system.ssd_path)
    role = next((c.get("description", "") for c in root.iter("{*}Component") if c.get("name") == name), "")
    return Contract(
        component=name,
        role=role,
        model=info.description.description or "",
        inputs=_ports(system, component, info, "input"),
        outputs=_ports(system, component, info, "output"),
        parameters=_parameters(info, bound),
        event_parameters=component.event_parameters,
        timing=_timing(system, component, info, system.default_experiment.step_size),
    )


def our_fmus() -> dict[str, Path]:
    """Our five FMI 2.0 FMUs, built first where missing or stale (as `run` builds them)."""
    from vtol_cosim.build.fmus import build_all, build_lock, discover_fmu_sources, stale_fmus
    from vtol_cosim.paths import build_dirs

    folder = build_dirs().fmus
    with build_lock(folder):
        stale = stale_fmus(folder)
        if stale:
            build_all(folder, stale)
    return {s.model_identifier: folder / f"{s.model_identifier}.fmu" for s in discover_fmu_sources()}


def contracts(fmus: dict[str, Path] | None = None) -> dict[str, Contract]:
    """Every component's contract, in the SSD's order, from the SSD and our FMUs (`our_fmus()`)."""
    from vtol_cosim.paths import scenario_dir, system_ssd

    fmus = our_fmus() if fmus is None else fmus
    system = read_ssd(system_ssd())
    return {
        c.name: contract_of(system, c.name, read_fmu_info(fmus[Path(c.source).stem]), scenario_dir())
        for c in system.components
    }
