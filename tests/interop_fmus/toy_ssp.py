"""A small SSP of the toy FMUs, written as plain text so that each test can change one detail.

The chain, with its closed-form Jacobi result in `chain_reference`:

    Oscillator.x --(x*FACTOR + OFFSET)--> Gain.u ;  Gain.y --> Integrator.u ;
    Gain.positive --> Integrator.enable
"""

from __future__ import annotations

import math
import zipfile
from dataclasses import dataclass
from pathlib import Path

FACTOR, OFFSET = 2.0, 1.0
OMEGA, X0_OSC = 2.0, 3.0
K, BIAS, X0_INT = 0.5, 1, 0.25

NAMESPACES = (
    'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
    'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
    'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
    'xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations"'
)

OSP_STEP = """<ssd:Annotations>
      <ssc:Annotation type="com.opensimulationplatform">
        <osp:Algorithm><osp:FixedStepAlgorithm baseStepSize="0.01"/></osp:Algorithm>
      </ssc:Annotation>
    </ssd:Annotations>"""

SSD = f"""<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription {NAMESPACES} name="toy-chain" version="1.0">
  <ssd:System name="chain">
    <ssd:Elements>
      <ssd:Component name="Oscillator" source="resources/InteropOscillator.fmu" type="application/x-fmu-sharedlibrary">
        <ssd:Connectors>
          <ssd:Connector name="x" kind="output"><ssc:Real unit="m"/></ssd:Connector>
        </ssd:Connectors>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding source="resources/oscillator.ssv"/>
        </ssd:ParameterBindings>
      </ssd:Component>
      <ssd:Component name="Gain" source="resources/InteropGain.fmu">
        <ssd:Connectors>
          <ssd:Connector name="u" kind="input"><ssc:Real unit="m"/></ssd:Connector>
          <ssd:Connector name="y" kind="output"><ssc:Real unit="m/s"/></ssd:Connector>
          <ssd:Connector name="positive" kind="output"><ssc:Boolean/></ssd:Connector>
        </ssd:Connectors>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding>
            <ssd:ParameterValues>
              <ssv:ParameterSet version="1.0" name="gain">
                <ssv:Parameters>
                  <ssv:Parameter name="k"><ssv:Real value="{K}"/></ssv:Parameter>
                  <ssv:Parameter name="negate"><ssv:Boolean value="false"/></ssv:Parameter>
                  <ssv:Parameter name="bias"><ssv:Integer value="{BIAS}"/></ssv:Parameter>
                </ssv:Parameters>
              </ssv:ParameterSet>
            </ssd:ParameterValues>
          </ssd:ParameterBinding>
        </ssd:ParameterBindings>
      </ssd:Component>
      <ssd:Component name="Integrator" source="resources/InteropIntegrator.fmu">
        <ssd:Connectors>
          <ssd:Connector name="u" kind="input"><ssc:Real unit="m/s"/></ssd:Connector>
          <ssd:Connector name="enable" kind="input"><ssc:Boolean/></ssd:Connector>
          <ssd:Connector name="x" kind="output"><ssc:Real unit="m"/></ssd:Connector>
        </ssd:Connectors>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding source="resources/integrator.ssv"/>
        </ssd:ParameterBindings>
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="Oscillator" startConnector="x" endElement="Gain" endConnector="u">
        <ssc:LinearTransformation factor="{FACTOR}" offset="{OFFSET}"/>
      </ssd:Connection>
      <ssd:Connection startElement="Gain" startConnector="y" endElement="Integrator" endConnector="u"/>
      <ssd:Connection startElement="Gain" startConnector="positive" endElement="Integrator" endConnector="enable"/>
    </ssd:Connections>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0" stopTime="1">
    {OSP_STEP}
  </ssd:DefaultExperiment>
</ssd:SystemStructureDescription>
"""


def ssv(name: str, **reals: float) -> str:
    """A parameter-values file holding the given Real parameters."""
    parameters = "".join(
        f'\n    <ssv:Parameter name="{key}"><ssv:Real value="{value!r}"/></ssv:Parameter>'
        for key, value in reals.items()
    )
    return (
        f'<?xml version="1.0" encoding="UTF-8"?>\n<ssv:ParameterSet {NAMESPACES} version="1.0" '
        f'name="{name}">\n  <ssv:Parameters>{parameters}\n  </ssv:Parameters>\n</ssv:ParameterSet>\n'
    )


SSV_FILES = {
    "resources/oscillator.ssv": ssv("oscillator", omega=OMEGA, x0=X0_OSC),
    "resources/integrator.ssv": ssv("integrator", x0=X0_INT),
}
FMUS = {
    "resources/InteropOscillator.fmu": "InteropOscillator",
    "resources/InteropGain.fmu": "InteropGain",
    "resources/InteropIntegrator.fmu": "InteropIntegrator",
}


def write_ssp(
    dest: Path,
    toys: dict[str, Path],
    ssd: str = SSD,
    extra_files: dict[str, str] | None = None,
    folder: bool = False,
) -> Path:
    """Pack `ssd` with the toy FMUs and the .ssv files into `dest` (a .ssp zip, or a folder)."""
    files = {**SSV_FILES, **(extra_files or {})}
    if folder:
        (dest / "resources").mkdir(parents=True, exist_ok=True)
        (dest / "SystemStructure.ssd").write_text(ssd)
        for arcname, text in files.items():
            (dest / arcname).write_text(text)
        for arcname, name in FMUS.items():
            (dest / arcname).write_bytes(toys[name].read_bytes())
        return dest
    with zipfile.ZipFile(dest, "w") as archive:
        archive.writestr("SystemStructure.ssd", ssd)
        for arcname, text in files.items():
            archive.writestr(arcname, text)
        for arcname, name in FMUS.items():
            archive.write(toys[name], arcname)
    return dest


@dataclass(frozen=True)
class ChainState:
    """The chain's outputs after step n of a Jacobi master with zero-order hold."""

    oscillator_x: float
    gain_y: float
    integrator_x: float


def chain_reference(steps: int, h: float) -> list[ChainState]:
    """Closed-form trajectory of the chain under libcosim's initialisation and Jacobi stepping.

    Initialisation: in initialisation mode the oscillator still shows its start value x = 0, so the
    gain leaves it with y = K*(FACTOR*0 + OFFSET) + BIAS; the inputs then take the outputs of the
    initialised FMUs. Each step every FMU advances from the outputs of the step before.
    """
    x_osc = [X0_OSC * math.cos(OMEGA * n * h) for n in range(steps + 1)]
    gain_y = [K * OFFSET + BIAS] + [K * (FACTOR * x_osc[n] + OFFSET) + BIAS for n in range(steps)]
    integ = [X0_INT]
    for n in range(steps):
        integ.append(integ[-1] + (h * gain_y[n] if gain_y[n] > 0 else 0.0))
    return [ChainState(*values) for values in zip(x_osc, gain_y, integ)]
