"""What differs between FMI 1.0 (co-simulation), 2.0 and 3.0 for the master: names, C types, life cycle.

- Function names: FMI 1.0's carry the model identifier (`Model_fmiDoStep`), 2.0's and 3.0's a prefix
  (`fmi2DoStep`, `fmi3DoStep`); FMI 3.0's getters and setters have one type per width
  (`fmi3GetFloat64`) and take the number of values after the array (`nValues`).
- C types: Boolean is a char in FMI 1.0, an int in 2.0 and a C bool in 3.0.
- Life cycle (as fmpy's simulate_fmu and libcosim do it): FMI 1.0 instantiateSlave -> start values
  -> initializeSlave(start, stop); FMI 2.0 instantiate -> setupExperiment -> start values ->
  enterInitializationMode -> exitInitializationMode; FMI 3.0 instantiateCoSimulation -> (bound
  structural parameters in configuration mode ->) start values -> enterInitializationMode(tolerance,
  start, stop) -> exitInitializationMode. FMI 3.0 moves an array whole: nValues counts its elements.
- Model exchange (FMI 2.0 and 3.0, master/model_exchange.py): fmi2Instantiate(fmi2ModelExchange)
  or fmi3InstantiateModelExchange, the same start values and initialisation, then the event
  iteration (fmi2NewDiscreteStates, fmi3UpdateDiscreteStates) and continuous-time mode; FMI 3.0
  names the derivatives fmi3GetContinuousStateDerivatives, FMI 2.0 fmi2GetDerivatives.
- Ending the simulation: FMI 2.0 fmi2DoStep returns fmi2Discard and fmi2GetBooleanStatus(
  fmi2Terminated) is true; FMI 3.0 fmi3DoStep sets terminateSimulation; FMI 1.0 has no such thing.

The per-step calls here go through function pointers of our own (`dll[name]`, argument types set
here, or none: every argument is a prebuilt ctypes object), as does FMI 1.0's initializeSlave:
fmpy's pointers for FMI 1.0 declare its status (and doStep's) as a string and would not report
them. The one-off calls of FMI 2.0 and 3.0 go through fmpy's methods (slave.py).
"""

from __future__ import annotations

import ctypes
from _ctypes import CFuncPtr
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial

import numpy as np
from fmpy import calloc, fmi1, fmi2, free
from fmpy.fmi1 import FMU1Slave
from fmpy.fmi2 import FMU2Model, FMU2Slave
from fmpy.fmi3 import FMU3Model, FMU3Slave
from numpy.typing import DTypeLike

ENDED = 6  # not an FMI status: what a step call returns when the FMU ended the simulation (FMI 3.0)
_TERMINATED, _LAST_SUCCESSFUL_TIME = 3, 2  # fmi2StatusKind values
_DOUBLE, _INT, _VOID = ctypes.c_double, ctypes.c_int, ctypes.c_void_p

# native FMI type -> (C type, numpy dtype) of the values a get or set moves
_CTypes = dict[str, tuple[type, DTypeLike]]
_COMMON: _CTypes = {"Real": (ctypes.c_double, np.float64), "Integer": (ctypes.c_int, np.int32)}
_FMI3_INTEGERS: _CTypes = {
    f"{sign}Int{bits}": (getattr(ctypes, f"c_{sign.lower()}int{bits}"), np.dtype(f"{sign.lower()}int{bits}"))
    for sign in ("", "U")
    for bits in (8, 16, 32, 64)
}
C_TYPES: dict[str, _CTypes] = {
    "1.0": {**_COMMON, "Boolean": (ctypes.c_int8, np.int8)},
    "2.0": {**_COMMON, "Boolean": (ctypes.c_int, np.int32)},
    "3.0": {
        "Float64": (ctypes.c_double, np.float64),
        "Float32": (ctypes.c_float, np.float32),
        **_FMI3_INTEGERS,
        "Boolean": (ctypes.c_bool, np.bool_),
    },
}


@dataclass(frozen=True)
class FmiApi:
    """The calls of one FMI version on one FMU's library, through its `interface` (CoSimulation,
    or ModelExchange: FMI 2.0 and 3.0, instantiated as fmpy's FMU2Model and FMU3Model)."""

    version: str
    model_identifier: str
    interface: str = "CoSimulation"

    @property
    def fmpy_class(self) -> type:
        if self.interface == "ModelExchange":
            return {"2.0": FMU2Model, "3.0": FMU3Model}[self.version]
        return {"1.0": FMU1Slave, "2.0": FMU2Slave, "3.0": FMU3Slave}[self.version]

    def name(self, base: str) -> str:
        """The C name of FMI function `base` (`DoStep`, `GetReal`, ...)."""
        if self.version == "1.0":
            return f"{self.model_identifier}_fmi{base}"
        return f"fmi{self.version[0]}{base}"

    def function(self, dll: ctypes.CDLL, base: str, *argtypes) -> CFuncPtr:
        """A function pointer of our own to `base`, returning the status as an int."""
        function = dll[self.name(base)]
        function.argtypes = argtypes
        function.restype = _INT
        return function

    def c_type(self, native_type: str) -> tuple[type, DTypeLike]:
        return C_TYPES[self.version][native_type]

    def transfer(
        self, dll: ctypes.CDLL, direction: str, native_type: str, component, references, size, pointer, values
    ) -> Callable[[], int]:
        """The get or set (`direction`) of a batch, bound to all its arguments (no argument types:
        each is a ctypes object already, and their conversion would cost as much as the call).
        `size` counts the references, `values` the values (FMI 3.0: more when arrays are among them)."""
        function = dll[self.name(f"{direction}{native_type}")]
        function.restype = _INT
        if self.version == "3.0":
            return partial(function, component, references, size, pointer, values)
        return partial(function, component, references, size, pointer)

    # -- the life cycle -----------------------------------------------------------------------
    def instantiate(self, fmu, logger: Callable[[int, bytes | None], None]):
        """Instantiate through fmpy with a logger of ours (status, message); returns what keeps the
        callbacks alive."""
        if self.version == "3.0":

            def log3(environment, status, category, message) -> None:
                logger(status, message)

            fmu.instantiate(loggingOn=True, logMessage=log3)
            return log3

        def log(environment, instance, status, category, message) -> None:
            logger(status, message)

        if self.version == "1.0":
            callbacks = fmi1.fmi1CallbackFunctions()
            callbacks.logger = fmi1.fmi1CallbackLoggerTYPE(log)
            callbacks.allocateMemory = fmi1.fmi1CallbackAllocateMemoryTYPE(calloc)
            callbacks.freeMemory = fmi1.fmi1CallbackFreeMemoryTYPE(free)
            fmu.instantiate(functions=callbacks, loggingOn=True)
        else:
            callbacks = fmi2.fmi2CallbackFunctions()
            callbacks.logger = fmi2.fmi2CallbackLoggerTYPE(log)
            callbacks.allocateMemory = fmi2.fmi2CallbackAllocateMemoryTYPE(calloc)
            callbacks.freeMemory = fmi2.fmi2CallbackFreeMemoryTYPE(free)
            fmu.instantiate(callbacks=callbacks, loggingOn=True)
        return callbacks

    def initialize_slave(self, dll, component, start: float, stop: float) -> int:
        """FMI 1.0's initializeSlave(start, stop) and its status (fmpy's declares a string and never
        checks it)."""
        initialize = self.function(dll, "InitializeSlave", _VOID, _DOUBLE, ctypes.c_char, _DOUBLE)
        return initialize(component, start, b"\x01", stop)

    def step_call(self, dll, component) -> tuple[Callable[[float, float, int], int], StepEnd]:
        """doStep bound to the instance (call it with t, h, 1) and what it knows of a simulation's end."""
        end = StepEnd()
        pointer = _VOID(component)
        if self.version == "1.0":
            step = self.function(dll, "DoStep", _VOID, _DOUBLE, _DOUBLE, ctypes.c_int8)
            return partial(step, pointer), end
        if self.version == "2.0":
            step = self.function(dll, "DoStep", _VOID, _DOUBLE, _DOUBLE, _INT)
            boolean_status = self.function(dll, "GetBooleanStatus", _VOID, _INT, ctypes.POINTER(_INT))
            real_status = self.function(dll, "GetRealStatus", _VOID, _INT, ctypes.POINTER(_DOUBLE))
            end.query = lambda: _fmi2_end(boolean_status, real_status, pointer)
            return partial(step, pointer), end
        step = self.function(dll, "DoStep", _VOID, _DOUBLE, _DOUBLE, ctypes.c_bool, *[_VOID] * 4)
        event, terminate, early = ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool()
        last = _DOUBLE()
        end.outputs = (event, terminate, early, last)  # alive as long as the call: the FMU writes them
        pointers = [ctypes.addressof(x) for x in end.outputs]

        def step3(t: float, h: float, no_prior_state: int) -> int:
            status = step(pointer, t, h, True, *pointers)
            if terminate.value and status <= 2:
                completed = status <= 1 and not early.value
                end.ended, end.last_time = True, t + h if completed else last.value
                return ENDED
            return status

        end.query = lambda: (end.ended, end.last_time)
        return step3, end


class StepEnd:
    """Whether an FMU ended the simulation in its last step, and the last time it reached then."""

    def __init__(self) -> None:
        self.ended = False
        self.last_time: float | None = None
        self.outputs: tuple = ()
        self.query: Callable[[], tuple[bool, float | None]] = lambda: (False, None)


def _fmi2_end(boolean_status, real_status, component) -> tuple[bool, float | None]:
    """After fmi2Discard: (fmi2Terminated, fmi2LastSuccessfulTime or None if the FMU cannot tell)."""
    terminated, last = _INT(0), _DOUBLE(0.0)
    if boolean_status(component, _TERMINATED, ctypes.byref(terminated)) > 1 or not terminated.value:
        return False, None
    if real_status(component, _LAST_SUCCESSFUL_TIME, ctypes.byref(last)) > 1:
        return True, None
    return True, last.value
