"""Build CArray3 (carray.c) with gcc: an FMI 3.0 co-simulation FMU with array variables (issue 25)."""

from __future__ import annotations

from pathlib import Path

import fmpy

from .toys import build_c_fmu

HERE = Path(__file__).resolve().parent

DESCRIPTION = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="CArray3" instantiationToken="{cme-CArray3}"
    generationTool="vtol-cosim tests" variableNamingConvention="structured">
  <CoSimulation modelIdentifier="CArray3" canHandleVariableCommunicationStepSize="true"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <UInt64 name="N" valueReference="1" causality="structuralParameter" variability="fixed" start="3"/>
    <Float64 name="K" valueReference="2" causality="parameter" variability="fixed" start="1 2 3 4">
      <Dimension start="2"/><Dimension start="2"/></Float64>
    <Float64 name="u" valueReference="3" causality="input" start="1 2"><Dimension start="2"/></Float64>
    <Float64 name="y" valueReference="4" causality="output"><Dimension start="2"/></Float64>
    <Float64 name="z" valueReference="5" causality="output"><Dimension valueReference="1"/></Float64>
    <Float64 name="M" valueReference="6" causality="output"><Dimension start="2"/><Dimension start="3"/></Float64>
    <Int32 name="n" valueReference="7" causality="output" variability="discrete"><Dimension start="2"/></Int32>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="4"/><Output valueReference="5"/><Output valueReference="6"/>
    <Output valueReference="7"/>
    <InitialUnknown valueReference="4"/><InitialUnknown valueReference="5"/>
    <InitialUnknown valueReference="6"/><InitialUnknown valueReference="7"/>
  </ModelStructure>
</fmiModelDescription>
"""


def build_carray(dest_dir: Path) -> Path:
    """`dest_dir/CArray3.fmu`."""
    return build_c_fmu(
        HERE / "carray.c",
        DESCRIPTION,
        dest_dir / "CArray3.fmu",
        fmpy.platform_tuple,
        ("-DFMI_VERSION=3", "-fvisibility=hidden"),
        (HERE / "fmi_stubs.c",),
    )
