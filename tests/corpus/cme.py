"""Build the model-exchange models of cme.c with gcc as FMI 2.0 or 3.0 ME-only FMUs: `Dahlquist2.fmu` ...

Each model's variables are listed once here and written into the modelDescription of either
version (FMI 2.0: ScalarVariables, derivative by index; FMI 3.0: typed variables, derivative by
value reference, the event indicators in ModelStructure).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import fmpy

from .toys import build_c_fmu

HERE = Path(__file__).resolve().parent


@dataclass(frozen=True)
class Var:
    name: str
    causality: str
    variability: str = "continuous"
    start: str | None = None
    derivative_of: str | None = None  # the state this is the derivative of
    integer: bool = False


TIME = Var("time", "independent")
MODELS: dict[str, tuple[int, tuple[Var, ...], tuple[str, ...]]] = {  # number in cme.c, variables, indicators
    "Dahlquist": (
        1,
        (
            TIME,
            Var("x", "output", start="1"),
            Var("der(x)", "local", derivative_of="x"),
            Var("k", "parameter", "fixed", "-1"),
            Var("u", "input", start="0"),
        ),
        (),
    ),
    "BouncingBall": (
        2,
        (
            TIME,
            Var("h", "output", start="1"),
            Var("der(h)", "local", derivative_of="h"),
            Var("v", "output", start="0"),
            Var("der(v)", "local", derivative_of="v"),
            Var("g", "parameter", "fixed", "-9.81"),
            Var("e", "parameter", "fixed", "0.7"),
            Var("v_min", "parameter", "fixed", "0.1"),
        ),
        ("h",),
    ),
    "VanDerPol": (
        3,
        (
            TIME,
            Var("x0", "output", start="2"),
            Var("der(x0)", "local", derivative_of="x0"),
            Var("x1", "output", start="0"),
            Var("der(x1)", "local", derivative_of="x1"),
            Var("mu", "parameter", "fixed", "1"),
        ),
        (),
    ),
    "Stair": (
        4,
        (
            TIME,
            Var("t_stop", "parameter", "fixed", "1e300"),
            Var("counter", "output", "discrete", integer=True),
            Var("increment", "input", "discrete", "1", integer=True),
        ),
        (),
    ),
}


def _initial(var: Var) -> str:
    if var.causality == "output" and var.start is not None:
        return ' initial="exact"'
    return ""


def _listed(tag: str, unknowns: str) -> str:
    """An FMI 2.0 ModelStructure list, left out when empty (the XSD wants one Unknown at least)."""
    return f"<{tag}>{unknowns}</{tag}>" if unknowns else ""


def _fmi2(identifier: str, variables: tuple[Var, ...], indicators: tuple[str, ...]) -> str:
    index = {v.name: k + 1 for k, v in enumerate(variables)}
    lines = []
    for v in variables:
        kind = "Integer" if v.integer else "Real"
        attributes = f' start="{v.start}"' if v.start is not None else ""
        if v.derivative_of:
            attributes += f' derivative="{index[v.derivative_of]}"'
        lines.append(
            f'<ScalarVariable name="{v.name}" valueReference="{index[v.name] - 1}" causality="{v.causality}"'
            f' variability="{v.variability}"{_initial(v)}><{kind}{attributes}/></ScalarVariable>'
        )
    outputs = "".join(f'<Unknown index="{index[v.name]}"/>' for v in variables if v.causality == "output")
    derivatives = "".join(f'<Unknown index="{index[v.name]}"/>' for v in variables if v.derivative_of)
    initial = "".join(
        f'<Unknown index="{index[v.name]}"/>'
        for v in variables
        if v.derivative_of or (v.causality == "output" and v.start is None)
    )
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="{identifier}" guid="{{cme-{identifier}}}"
    generationTool="vtol-cosim tests" variableNamingConvention="flat"
    numberOfEventIndicators="{len(indicators)}">
  <ModelExchange modelIdentifier="{identifier}" canGetAndSetFMUstate="true" canSerializeFMUstate="true"/>
  <ModelVariables>{"".join(lines)}</ModelVariables>
  <ModelStructure>{_listed("Outputs", outputs)}{_listed("Derivatives", derivatives)}{_listed("InitialUnknowns", initial)}</ModelStructure>
</fmiModelDescription>
"""


def _fmi3(identifier: str, variables: tuple[Var, ...], indicators: tuple[str, ...]) -> str:
    vr = {v.name: k for k, v in enumerate(variables)}
    lines = []
    for v in variables:
        kind = "Int32" if v.integer else "Float64"
        attributes = f' start="{v.start}"' if v.start is not None else ""
        if v.derivative_of:
            attributes += f' derivative="{vr[v.derivative_of]}"'
        lines.append(
            f'<{kind} name="{v.name}" valueReference="{vr[v.name]}" causality="{v.causality}"'
            f' variability="{v.variability}"{_initial(v)}{attributes}/>'
        )
    outputs = "".join(
        f'<Output valueReference="{vr[v.name]}"/>' for v in variables if v.causality == "output"
    )
    derivatives = "".join(
        f'<ContinuousStateDerivative valueReference="{vr[v.name]}"/>' for v in variables if v.derivative_of
    )
    initial = "".join(
        f'<InitialUnknown valueReference="{vr[v.name]}"/>'
        for v in variables
        if v.derivative_of or (v.causality == "output" and v.start is None)
    )
    events = "".join(f'<EventIndicator valueReference="{vr[name]}"/>' for name in indicators)
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="{identifier}" instantiationToken="{{cme-{identifier}}}"
    generationTool="vtol-cosim tests" variableNamingConvention="flat">
  <ModelExchange modelIdentifier="{identifier}" canGetAndSetFMUState="true" canSerializeFMUState="true"/>
  <ModelVariables>{"".join(lines)}</ModelVariables>
  <ModelStructure>{outputs}{derivatives}{initial}{events}</ModelStructure>
</fmiModelDescription>
"""


def build_me_fmu(dest_dir: Path, model: str, version: int) -> Path:
    """`dest_dir/<model><version>.fmu`: `model` of cme.c as an FMI `version` (2 or 3) ME-only FMU."""
    number, variables, indicators = MODELS[model]
    identifier = f"{model}{version}"
    description = (_fmi2 if version == 2 else _fmi3)(identifier, variables, indicators)
    return build_c_fmu(
        HERE / "cme.c",
        description,
        dest_dir / f"{identifier}.fmu",
        fmpy.platform_tuple if version == 3 else fmpy.platform,
        (f"-DFMI_VERSION={version}", f"-DMODEL={number}", "-fvisibility=hidden"),
        (HERE / "fmi_stubs.c",),
    )
