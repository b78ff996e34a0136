"""vtol-cosim: an fmpy-based SSP co-simulation master, the VTOL study's FMUs and the `vtol-cosim` command.

The library (docs/api.md):

    import vtol_cosim

    result = vtol_cosim.run("calm", stop=10.0, parameters={"Wind.W20": 15.4})
    frame = result.to_pandas()

    with vtol_cosim.Simulation("calm", stop=10.0) as sim:
        sim.initialize()
        sim.simulate_until(5.0)
        print(sim.get("Plant.z"))

The names are imported when first used, so that `import vtol_cosim` (and the command line's
`--help`) stays quick.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

if TYPE_CHECKING:
    from vtol_cosim.api import Result, Simulation, SimulationState, open_source, run
    from vtol_cosim.errors import (
        ConfigurationError,
        FmuError,
        Interrupted,
        OutputError,
        SimulationEnded,
        StepFailure,
        VtolCosimError,
    )
    from vtol_cosim.master.coupling_settings import CouplingSettings, StepControl
    from vtol_cosim.master.execution import ExecutionReport
    from vtol_cosim.master.extrapolation import ExtrapolationSettings, InputExtrapolation
    from vtol_cosim.master.time_grid import TimeGrid
    from vtol_cosim.session import Session

_HOMES = {
    "run": "vtol_cosim.api",
    "Result": "vtol_cosim.api",
    "Simulation": "vtol_cosim.api",
    "SimulationState": "vtol_cosim.api",
    "open_source": "vtol_cosim.api",
    "Session": "vtol_cosim.session",
    "ExecutionReport": "vtol_cosim.master.execution",
    "TimeGrid": "vtol_cosim.master.time_grid",
    "CouplingSettings": "vtol_cosim.master.coupling_settings",
    "StepControl": "vtol_cosim.master.coupling_settings",
    "ExtrapolationSettings": "vtol_cosim.master.extrapolation",
    "InputExtrapolation": "vtol_cosim.master.extrapolation",
    "VtolCosimError": "vtol_cosim.errors",
    "ConfigurationError": "vtol_cosim.errors",
    "FmuError": "vtol_cosim.errors",
    "StepFailure": "vtol_cosim.errors",
    "SimulationEnded": "vtol_cosim.errors",
    "OutputError": "vtol_cosim.errors",
    "Interrupted": "vtol_cosim.errors",
}

__all__ = [  # the names of _HOMES, written out for the tools that read __all__ without running it
    "ConfigurationError",
    "CouplingSettings",
    "ExecutionReport",
    "ExtrapolationSettings",
    "FmuError",
    "InputExtrapolation",
    "Interrupted",
    "OutputError",
    "Result",
    "Session",
    "Simulation",
    "SimulationEnded",
    "SimulationState",
    "StepControl",
    "StepFailure",
    "TimeGrid",
    "VtolCosimError",
    "__version__",
    "open_source",
    "run",
]


def __getattr__(name: str) -> Any:
    """The public names, imported from their modules on first use (PEP 562)."""
    home = _HOMES.get(name)
    if home is None:
        raise AttributeError(f"module 'vtol_cosim' has no attribute {name!r}")
    value = getattr(importlib.import_module(home), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)
