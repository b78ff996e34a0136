"""The communication step a system's FMUs suggest, for a system whose SSD gives none.

SSP 1.0's DefaultExperiment has start and stop times only (the step comes from a tool's annotation,
`osp:FixedStepAlgorithm`); FMI 2.0 and 3.0 FMUs may suggest one in their own DefaultExperiment
(`stepSize`). Where every FMU that suggests a step suggests the same, that step is the run's.
"""

from __future__ import annotations

from vtol_cosim.errors import ConfigurationError
from vtol_cosim.plan.model_description import read_fmu_info
from vtol_cosim.ssp.reader import System


def agreed_fmu_step(system: System) -> float | None:
    """The stepSize every FMU of `system` that gives one gives, or None (none given, they differ,
    or an FMU cannot be read: the checks report that one)."""
    steps = set()
    for component in system.components:
        try:
            experiment = read_fmu_info(component.fmu_path).description.defaultExperiment
        except ConfigurationError:
            return None
        text = None if experiment is None else experiment.stepSize
        if text is not None:
            try:
                steps.add(float(text))
            except ValueError:
                return None
    return steps.pop() if len(steps) == 1 else None
