"""Build CToy (cversions.c) as an FMI 1.0, 2.0 or 3.0 co-simulation FMU with gcc: `CToy1.fmu` ...

The same model in each version (see cversions.c), each with the modelDescription of its version
(FMI 3.0's y has the unit m through a declared type),
so that one system can mix the three and a test can compare them with fmpy's FMU1Slave,
FMU2Slave and FMU3Slave driven by hand.
"""

from __future__ import annotations

from pathlib import Path

import fmpy

from .toys import build_c_fmu

HERE = Path(__file__).resolve().parent

# name, value reference, causality, variability, FMI 1.0/2.0 type, start
VARIABLES = (
    ("u", 0, "input", "continuous", "Real", "0"),
    ("v", 1, "input", "continuous", "Real", "0"),
    ("k", 2, "parameter", "fixed", "Real", "1"),
    ("x0", 3, "parameter", "fixed", "Real", "0"),
    ("x", 4, "output", "continuous", "Real", None),
    ("y", 5, "output", "continuous", "Real", None),
    ("t_end", 6, "parameter", "tunable", "Real", "1e300"),
    ("i", 7, "input", "discrete", "Integer", "0"),
    ("j", 8, "output", "discrete", "Integer", None),
    ("b", 9, "input", "discrete", "Boolean", "false"),
    ("c", 10, "output", "discrete", "Boolean", None),
)


def _scalar_variables(version: int) -> str:
    """The ModelVariables of FMI 1.0 (parameters are variability="parameter") or 2.0."""
    lines = []
    for name, vr, causality, variability, type_name, start in VARIABLES:
        if version == 1 and causality == "parameter":
            kind = 'variability="parameter"'
        else:
            kind = f'causality="{causality}" variability="{variability}"'
        value = f'<{type_name} start="{start}"/>' if start is not None else f"<{type_name}/>"
        lines.append(
            f'    <ScalarVariable name="{name}" valueReference="{vr}" {kind}>{value}</ScalarVariable>'
        )
    return "\n".join(lines)


_FMI1 = f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="1.0" modelName="CToy1" modelIdentifier="CToy1"
    guid="{{5c0d9a1e-cfa0-4000-8000-000000000011}}" generationTool="vtol-cosim tests"
    numberOfContinuousStates="0" numberOfEventIndicators="0">
  <ModelVariables>
{_scalar_variables(1)}
  </ModelVariables>
  <Implementation><CoSimulation_StandAlone>
    <Capabilities canHandleVariableCommunicationStepSize="true"/>
  </CoSimulation_StandAlone></Implementation>
</fmiModelDescription>
"""

_FMI2 = f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="CToy2" guid="{{5c0d9a1e-cfa0-4000-8000-000000000012}}"
    generationTool="vtol-cosim tests" variableNamingConvention="flat">
  <CoSimulation modelIdentifier="CToy2" canHandleVariableCommunicationStepSize="true"/>
  <ModelVariables>
{_scalar_variables(2)}
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="5" dependencies=""/><Unknown index="6" dependencies=""/>
      <Unknown index="9" dependencies=""/><Unknown index="11" dependencies=""/></Outputs>
    <InitialUnknowns><Unknown index="5"/><Unknown index="6"/><Unknown index="9"/><Unknown index="11"/>
      </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"""

_FMI3 = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="CToy3"
    instantiationToken="{5c0d9a1e-cfa0-4000-8000-000000000013}"
    generationTool="vtol-cosim tests" variableNamingConvention="flat">
  <CoSimulation modelIdentifier="CToy3" canHandleVariableCommunicationStepSize="true"/>
  <UnitDefinitions><Unit name="m"><BaseUnit m="1"/></Unit></UnitDefinitions>
  <TypeDefinitions><Float64Type name="Length" unit="m"/></TypeDefinitions>
  <ModelVariables>
    <Float64 name="time" valueReference="12" causality="independent" variability="continuous"/>
    <Float64 name="u" valueReference="0" causality="input" start="0"/>
    <Float64 name="v" valueReference="1" causality="input" start="0"/>
    <Float64 name="k" valueReference="2" causality="parameter" variability="fixed" start="1"/>
    <Float64 name="x0" valueReference="3" causality="parameter" variability="fixed" start="0"/>
    <Float64 name="x" valueReference="4" causality="output"/>
    <Float64 name="y" valueReference="5" causality="output" declaredType="Length"/>
    <Float64 name="t_end" valueReference="6" causality="parameter" variability="tunable" start="1e300"/>
    <Int32 name="i" valueReference="7" causality="input" start="0"/>
    <Int64 name="j" valueReference="8" causality="output"/>
    <Boolean name="b" valueReference="9" causality="input" start="false"/>
    <Boolean name="c" valueReference="10" causality="output"/>
    <Float32 name="yf" valueReference="11" causality="output"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="4"/><Output valueReference="5"/><Output valueReference="8"/>
    <Output valueReference="10"/><Output valueReference="11"/>
    <InitialUnknown valueReference="4"/><InitialUnknown valueReference="5"/>
    <InitialUnknown valueReference="8"/>
    <InitialUnknown valueReference="10"/><InitialUnknown valueReference="11"/>
  </ModelStructure>
</fmiModelDescription>
"""

DESCRIPTIONS = {1: _FMI1, 2: _FMI2, 3: _FMI3}


def build_ctoy(dest_dir: Path, version: int) -> Path:
    """`dest_dir/CToy<version>.fmu`: cversions.c compiled for FMI `version` (1, 2 or 3)."""
    return build_c_fmu(
        HERE / "cversions.c",
        DESCRIPTIONS[version],
        dest_dir / f"CToy{version}.fmu",
        fmpy.platform_tuple if version == 3 else fmpy.platform,
        (f"-DFMI_VERSION={version}", "-fvisibility=hidden"),
    )
