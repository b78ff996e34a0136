"""Build CToy (cversions.c) as an FMI 1.0, 2.0 or 3.0 co-simulation FMU with gcc: `CToy1.fmu` ...

The same model in each version (see cversions.c), each with the modelDescription of its version,
so that one system can mix the three and a test can compare them with fmpy's FMU1Slave,
FMU2Slave and FMU3Slave driven by hand.
"""

from __future__ import annotations

import subprocess
import tempfile
import zipfile
from pathlib import Path

import fmpy

HERE = Path(__file__).resolve().parent

_FMI1 = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="1.0" modelName="CToy1" modelIdentifier="CToy1"
    guid="{5c0d9a1e-cfa0-4000-8000-000000000011}" generationTool="vtol-cosim tests"
    numberOfContinuousStates="0" numberOfEventIndicators="0">
  <ModelVariables>
    <ScalarVariable name="u" valueReference="0" causality="input"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="v" valueReference="1" causality="input"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="k" valueReference="2" variability="parameter"><Real start="1"/></ScalarVariable>
    <ScalarVariable name="x0" valueReference="3" variability="parameter"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="x" valueReference="4" causality="output"><Real/></ScalarVariable>
    <ScalarVariable name="y" valueReference="5" causality="output"><Real/></ScalarVariable>
    <ScalarVariable name="t_end" valueReference="6" variability="parameter">
      <Real start="1e300"/></ScalarVariable>
    <ScalarVariable name="i" valueReference="7" causality="input" variability="discrete"><Integer start="0"/>
      </ScalarVariable>
    <ScalarVariable name="j" valueReference="8" causality="output" variability="discrete">
      <Integer/></ScalarVariable>
    <ScalarVariable name="b" valueReference="9" causality="input" variability="discrete">
      <Boolean start="false"/>
      </ScalarVariable>
    <ScalarVariable name="c" valueReference="10" causality="output" variability="discrete"><Boolean/>
      </ScalarVariable>
  </ModelVariables>
  <Implementation><CoSimulation_StandAlone>
    <Capabilities canHandleVariableCommunicationStepSize="true"/>
  </CoSimulation_StandAlone></Implementation>
</fmiModelDescription>
"""

_FMI2 = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="CToy2" guid="{5c0d9a1e-cfa0-4000-8000-000000000012}"
    generationTool="vtol-cosim tests" variableNamingConvention="flat">
  <CoSimulation modelIdentifier="CToy2" canHandleVariableCommunicationStepSize="true"/>
  <ModelVariables>
    <ScalarVariable name="u" valueReference="0" causality="input" variability="continuous"><Real start="0"/>
      </ScalarVariable>
    <ScalarVariable name="v" valueReference="1" causality="input" variability="continuous"><Real start="0"/>
      </ScalarVariable>
    <ScalarVariable name="k" valueReference="2" causality="parameter" variability="fixed"><Real start="1"/>
      </ScalarVariable>
    <ScalarVariable name="x0" valueReference="3" causality="parameter" variability="fixed"><Real start="0"/>
      </ScalarVariable>
    <ScalarVariable name="x" valueReference="4" causality="output" variability="continuous">
      <Real/></ScalarVariable>
    <ScalarVariable name="y" valueReference="5" causality="output" variability="continuous">
      <Real/></ScalarVariable>
    <ScalarVariable name="t_end" valueReference="6" causality="parameter" variability="tunable">
      <Real start="1e300"/></ScalarVariable>
    <ScalarVariable name="i" valueReference="7" causality="input" variability="discrete"><Integer start="0"/>
      </ScalarVariable>
    <ScalarVariable name="j" valueReference="8" causality="output" variability="discrete"><Integer/>
      </ScalarVariable>
    <ScalarVariable name="b" valueReference="9" causality="input" variability="discrete">
      <Boolean start="false"/>
      </ScalarVariable>
    <ScalarVariable name="c" valueReference="10" causality="output" variability="discrete"><Boolean/>
      </ScalarVariable>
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
  <ModelVariables>
    <Float64 name="time" valueReference="12" causality="independent" variability="continuous"/>
    <Float64 name="u" valueReference="0" causality="input" start="0"/>
    <Float64 name="v" valueReference="1" causality="input" start="0"/>
    <Float64 name="k" valueReference="2" causality="parameter" variability="fixed" start="1"/>
    <Float64 name="x0" valueReference="3" causality="parameter" variability="fixed" start="0"/>
    <Float64 name="x" valueReference="4" causality="output"/>
    <Float64 name="y" valueReference="5" causality="output"/>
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
    name = f"CToy{version}"
    target = dest_dir / f"{name}.fmu"
    folder = fmpy.platform_tuple if version == 3 else fmpy.platform
    with tempfile.TemporaryDirectory() as tmp:
        library = Path(tmp) / f"{name}{fmpy.sharedLibraryExtension}"
        subprocess.run(
            [
                "gcc",
                "-shared",
                "-fPIC",
                "-O1",
                f"-DFMI_VERSION={version}",
                "-fvisibility=hidden",
                "-Wall",
                "-Wextra",
                "-Wno-unused-parameter",
                "-Werror",
                "-o",
                str(library),
                str(HERE / "cversions.c"),
            ],
            check=True,
        )
        with zipfile.ZipFile(target, "w") as zf:
            zf.writestr("modelDescription.xml", DESCRIPTIONS[version])
            zf.write(library, f"binaries/{folder}/{library.name}")
    return target
