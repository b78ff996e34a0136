"""One FMU instance (FMI 1.0, 2.0 or 3.0, over fmpy's FMU1Slave, FMU2Slave or FMU3Slave), its I/O
batched through cached ctypes arrays.

Value references are resolved once; each get/set is one call of the FMU's own fmi2GetReal,
fmi3GetFloat64, ... on pointers into the run's flat numpy buffers (no per-call list or array
building as in fmpy's `getReal`). The calls go through function pointers of their own with every
argument prebuilt as a ctypes object (fmpy's pointers carry `argtypes`, whose conversion costs as
much again as the call), and a type with nothing to read or write is not called at all. Values
whose C type is not the buffer's (an FMI 1.0 char Boolean, an FMI 3.0 Float32 or Int64) go
through a staging array of their own C type, copied (and range-checked into 32-bit Integers)
after each get and before each set. What differs between the FMI versions is in fmi_api.py.

Every status worse than a warning, and every message the FMU logs with status error or fatal
during a call (how our pythonfmu FMUs report a failure in a call that has no status of its own),
becomes our `FmuError` naming the component, the call and the time, in one place: `check`.
The per-step calls are `BoundCall`s (`set_calls`, `get_calls`, run by `call_checked`; `step_call`
for doStep); the one-off calls (start values, setupExperiment, entering and leaving
initialisation, terminate) go through fmpy's methods, which raise `FMICallException` for a
status worse than a warning and log through fmpy's call logger; but FMI 1.0's initializeSlave,
whose status fmpy declares as a string and never checks, is our own call (fmi_api.py).
After a fatal status FMI allows no further call on the instance, so it is then not freed; after
an error only freeing it, so it is freed without terminating. An FMU that ends the simulation
raises `SimulationEnded`.
"""

from __future__ import annotations

import ctypes
import re
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from fmpy.fmi1 import FMICallException

from vtol_cosim.errors import ConfigurationError, FmuError, SimulationEnded, StepFailure
from vtol_cosim.master.fmi_api import ENDED, FmiApi
from vtol_cosim.master.routing import DTYPES, ReadWhole, SignalBuffers
from vtol_cosim.plan.resolve import ComponentPlan
from vtol_cosim.ssp.archive import UnpackedFmus

# an FMI get or set bound to all its arguments, the FMI function's name, the slave it belongs to
BoundCall = tuple[Callable[[], int], str, "Slave"]
STATUS = {0: "ok", 1: "warning", 2: "discard", 3: "error", 4: "fatal", 5: "pending", ENDED: "ended"}
KEPT_MESSAGES = 20
_INT32 = np.iinfo(np.int32)


class NativeCall(NamedTuple):
    """An FMI call as the addresses a compiled loop calls it with (a doStep has no references)."""

    function: int
    component: int
    references: int = 0
    size: int = 0
    values: int = 0


@dataclass(frozen=True)
class NativeCalls:
    """A slave's per-step calls for a compiled loop (compiled_loop.py): its sets, its doStep and its
    gets, the same calls as `set_calls`, `step_call` and `get_calls`; `holds_gil`: the FMU is
    pythonfmu's, whose calls take the GIL anyway (see `_hot_path_library`)."""

    sets: tuple[NativeCall, ...]
    step: NativeCall
    gets: tuple[NativeCall, ...]
    holds_gil: bool


class _Batch:
    """The variables of one native FMI type among a component's slots of one buffer, and their call.

    The values live in `values` (a view into the buffer) when the type's C type is the buffer's;
    otherwise in a staging array of the C type, copied to or from the slots at `positions`.
    """

    def __init__(
        self,
        api: FmiApi,
        native_type: str,
        references: list[int],
        values: np.ndarray,
        positions: list[int],
        signal_type: str,
    ) -> None:
        self.native_type = native_type
        self.size = ctypes.c_size_t(len(references))
        self.n_values = ctypes.c_size_t(len(positions))  # more than references: FMI 3.0 arrays
        self.references = (ctypes.c_uint * len(references))(*references)
        c_type, dtype = api.c_type(native_type)
        direct = np.dtype(dtype) == np.dtype(DTYPES[signal_type]) and positions == list(range(len(values)))
        self.slots = values
        self.positions = np.array(positions, dtype=np.intp)
        self.staging = staging = None if direct else np.zeros(len(positions), dtype)
        target = values if staging is None else staging
        self.pointer: ctypes._Pointer[Any] = target.ctypes.data_as(ctypes.POINTER(c_type))
        self.checked = not direct and np.dtype(dtype).kind in "iu" and np.dtype(dtype).itemsize >= 4

    def native(self, function: int, component: int) -> NativeCall | None:
        """This batch's call as addresses for a compiled loop (compiled_loop.py), given its FMI
        function's and the instance's; None if its values go through staging."""
        if self.staging is not None:
            return None
        values = ctypes.cast(self.pointer, ctypes.c_void_p).value or 0
        return NativeCall(function, component, ctypes.addressof(self.references), self.size.value, values)

    def call(
        self, api: FmiApi, dll: ctypes.CDLL, direction: str, component: ctypes.c_void_p, name: str
    ) -> tuple[Callable[[], int], str]:
        """The FMI call that moves this batch (`direction` Get or Set), bound to all its arguments."""
        raw = api.transfer(
            dll,
            direction,
            self.native_type,
            component,
            self.references,
            self.size,
            self.pointer,
            self.n_values,
        )
        call = api.name(f"{direction}{self.native_type}")
        if self.staging is None:
            return raw, call
        staging, slots, positions, checked = self.staging, self.slots, self.positions, self.checked

        if direction == "Get":

            def get() -> int:
                status = raw()
                if checked and len(staging) and (staging.max() > _INT32.max or staging.min() < _INT32.min):
                    bad = int(staging[(staging > _INT32.max) | (staging < _INT32.min)][0])
                    raise StepFailure(name, call, None, f"value {bad} does not fit a 32-bit Integer")
                slots[positions] = staging
                return status

            return get, call

        def put() -> int:
            staging[:] = slots[positions]
            return raw()

        return put, call


_MISSING_FUNCTION = re.compile(r"undefined symbol: (fmi[123]?[A-Za-z]+)\b")


def call_checked(calls: list[BoundCall], time: float | None) -> None:
    """Make each call; a status worse than a warning goes to its slave's `check` (which raises)."""
    for function, call, slave in calls:
        status = function()
        if status > 1:
            slave.check(status, call, time)


def native_groups(plan: ComponentPlan, names: tuple[str, ...]) -> dict[str, list[int]]:
    """The positions of `names` grouped by their native FMI type, in order of first appearance."""
    groups: dict[str, list[int]] = {}
    for position, name in enumerate(names):
        groups.setdefault(plan.info.native_type(plan.info.variables[name]), []).append(position)
    return groups


class Slave:
    """An instantiated FMU of one component; use as a context manager so it is always freed."""

    def __init__(
        self,
        plan: ComponentPlan,
        k: int,
        buffers: SignalBuffers,
        read_all: ReadWhole = True,
        folders: UnpackedFmus | None = None,
    ) -> None:
        """`read_all`: the types of which to read every output after each step (to record them; True:
        all), not only the connected ones;
        `folders`: where its FMU is unpacked, shared with the other slaves of its session (default:
        a folder of its own)."""
        self.name = plan.name
        self._folders = UnpackedFmus() if folders is None else folders
        self.plan = plan
        self.api = FmiApi(plan.info.fmi_version, plan.info.identifier(plan.interface), plan.interface)
        self.tolerance: float | None = None  # given to the FMU at setupExperiment or initialisation
        self._unpacked: tuple | None = None  # the key of its FMU's folder, shared in `_folders` (archive.py)
        self._fmu: Any | None = None  # fmpy's FMU1Slave, FMU2Slave, ... (untyped: Any)
        self._initialized = False
        self._stepping = False
        self._times = (0.0, 0.0)
        self.messages: deque[str] = deque(maxlen=KEPT_MESSAGES)
        self._error_logged = False
        self._fatal = False
        self._errored = False
        self._all_outputs = self._batches(buffers.output_layout(k, read_all=True))
        self._step_outputs = self._batches(buffers.output_layout(k, read_all))
        self._inputs = self._batches(buffers.input_layout(k))
        self._strings = buffers.string_layout(k)
        self.native: NativeCalls | None = None  # once instantiated (`_native_calls`)

    def _batches(self, layout: dict[str, tuple[tuple[str, ...], np.ndarray]]) -> list[_Batch]:
        return [
            _Batch(
                self.api,
                native,
                self._references(tuple(names[i] for i in positions)),
                values,
                positions,
                signal_type,
            )
            for signal_type, (names, values) in layout.items()
            for native, positions in native_groups(self.plan, names).items()
        ]

    def _references(self, names: tuple[str, ...]) -> list[int]:
        """The value references of one call moving `names`: an FMI 3.0 array's elements (always
        all of them, in order: FMI 3.0 moves an array whole) give its one reference."""
        info, references, k = self.plan.info, [], 0
        while k < len(names):
            found = info.element_of(names[k])
            if found is None:
                references.append(info.variables[names[k]].valueReference)
                k += 1
                continue
            array = found[0]
            whole = tuple(n for n, (a, _) in info.elements.items() if a == array.name)
            if names[k : k + len(whole)] != whole:
                given = [n for n in names if info.elements.get(n, ("",))[0] == array.name]
                raise ConfigurationError(
                    f"{self.name}.{array.name} is an array: connect all its {len(whole)} elements "
                    f"or none (connected: {', '.join(given)})",
                    variable=f"{self.name}.{array.name}",
                )
            references.append(array.valueReference)
            k += len(whole)
        return references

    # -- life cycle -------------------------------------------------------------------------
    def __enter__(self) -> Slave:  # noqa: PYI034 - Python 3.10 has no typing.Self
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _log(self, status: int, message: bytes | None) -> None:
        """The FMU's logger: keeps its last messages, to explain a failing call.

        No fmpy logger proxy: it formats printf arguments through one process-wide logger pointer,
        so every instance's messages would reach the last-registered logger, and a freed one would
        crash the process at the next message. The message argument is taken as the text (as
        pythonfmu sends it); printf arguments of other FMUs are not expanded.
        """
        text = (message or b"").decode("utf-8", "replace").strip()
        if text:
            self.messages.append(f"[{STATUS.get(status, status)}] {text}")
        if status >= 3:
            self._error_logged = True

    def instantiate(self) -> None:
        description = self.plan.info.description
        token = description.instantiationToken if self.api.version == "3.0" else description.guid
        call = self.api.name("InstantiateSlave" if self.api.version == "1.0" else "Instantiate")
        folder, self._unpacked = self._folders.acquire(Path(self.plan.info.path))
        try:
            self._fmu = self.api.fmpy_class(
                guid=token,
                unzipDirectory=str(folder),
                modelIdentifier=self.api.model_identifier,
                instanceName=self.name,
            )
            self._callbacks = self.api.instantiate(self._fmu, self._log)
        except AttributeError as error:  # fmpy binds every function of the interface when loading
            missing = _MISSING_FUNCTION.search(str(error))
            if missing is None:
                raise FmuError(self.name, call, None, str(error)) from None
            raise ConfigurationError(
                f"the FMU's binary has no {missing[1]}, a function of its {self.api.interface} interface",
                file=self.plan.info.path,
                element=self.name,
            ) from None
        except Exception as error:  # noqa: BLE001 - fmpy raises plain Exceptions when loading or instantiating
            said = next((f": {m}" for m in reversed(self.messages) if not m.startswith("[ok]")), "")
            raise FmuError(self.name, call, None, f"{error}{said}") from None
        finally:
            if self._fmu is not None and self._by_pythonfmu:  # or the process may abort at exit
                from vtol_fmi.host_exit import reset_interpreter_state  # here: only pythonfmu's FMUs need it

                reset_interpreter_state(self._fmu.dll)  # (vtol_fmi/host_exit.py)
        dll = self._hot_path_library(self._fmu.dll)
        self._dll = self._fmu.dll
        self._component = self._fmu.component
        component = ctypes.c_void_p(self._component)
        self._all_output_calls = self._bound(self._all_outputs, dll, "Get", component)
        self.get_calls = self._bound(self._step_outputs, dll, "Get", component)
        self.set_calls = self._bound(self._inputs, dll, "Set", component)
        strings_out, strings_in = self._string_calls()
        self._all_output_calls += strings_out
        self.get_calls += strings_out
        self.set_calls += strings_in
        self._bind_step(dll)
        self.native = self._native_calls(dll)

    def _native_calls(self, dll: ctypes.CDLL) -> NativeCalls | None:
        """The per-step calls as addresses, for a compiled loop: only FMI 2.0 co-simulation with
        every value in the buffers (no staging, no Strings); None otherwise."""
        strings = len(self.set_calls) != len(self._inputs) or len(self.get_calls) != len(self._step_outputs)
        if self.api.version != "2.0" or self.plan.interface != "CoSimulation" or strings:
            return None

        def address(base: str) -> int:
            return ctypes.cast(dll[self.api.name(base)], ctypes.c_void_p).value or 0

        component = self._component
        sets = [b.native(address(f"Set{b.native_type}"), component) for b in self._inputs]
        gets = [b.native(address(f"Get{b.native_type}"), component) for b in self._step_outputs]
        if None in sets or None in gets:
            return None
        return NativeCalls(
            tuple(c for c in sets if c is not None),
            NativeCall(address("DoStep"), component),
            tuple(c for c in gets if c is not None),
            self._by_pythonfmu,
        )

    def _bind_step(self, dll: ctypes.CDLL) -> None:
        """`step_call` (call it with t, h, 1; it returns the status), `_step_end` and `step_name`."""
        self.step_call, self._step_end = self.api.step_call(dll, self._component)
        self.step_name = self.api.name("DoStep")

    def _string_calls(self) -> tuple[list[BoundCall], list[BoundCall]]:
        """The gets of the connected String outputs and the sets of the connected String inputs, as
        bound calls (through fmpy's getString and setString: Strings are Python objects here, in
        buffers of their own that only this process holds)."""
        if not self._strings[0]:
            return [], []
        (outputs, output_view), (inputs, input_view) = self._strings[0]["String"], self._strings[1]["String"]
        get_name, set_name = self.api.name("GetString"), self.api.name("SetString")
        read, written = self.plan.value_references(outputs), self.plan.value_references(inputs)

        def get() -> int:
            values = self._through_fmpy(get_name, None, self._instance.getString, read)
            output_view[:] = [v.decode("utf-8") if isinstance(v, bytes) else (v or "") for v in values]
            return 0

        def put() -> int:
            self._through_fmpy(set_name, None, self._instance.setString, written, list(input_view))
            return 0

        return ([(get, get_name, self)] if outputs else []), ([(put, set_name, self)] if inputs else [])

    def _bound(
        self, batches: list[_Batch], dll: ctypes.CDLL, direction: str, component: ctypes.c_void_p
    ) -> list[BoundCall]:
        return [(*b.call(self.api, dll, direction, component, self.name), self) for b in batches]

    def _hot_path_library(self, dll: ctypes.CDLL) -> ctypes.CDLL:
        """The FMU's library for the per-step calls: as a `PyDLL` (the GIL stays held) for FMUs made
        by pythonfmu, whose every call takes the GIL anyway and logs from the calling thread; so
        ctypes need not release the GIL for pythonfmu to take it back at once. Other FMUs may run
        long or call back from threads of their own: they keep the releasing `CDLL`."""
        if self._by_pythonfmu:
            return ctypes.PyDLL(dll._name, handle=dll._handle)
        return dll

    @property
    def _instance(self) -> Any:
        """fmpy's instance (FMU1Slave, FMU2Slave, FMU2Model, ...); an FmuError before `instantiate`
        or after `close`, when FMI allows no call."""
        if self._fmu is None:
            raise FmuError(self.name, "an FMI call", None, "the FMU is not instantiated (or was freed)")
        return self._fmu

    @property
    def _by_pythonfmu(self) -> bool:
        """Whether its modelDescription's generationTool is pythonfmu or pythonfmu3."""
        return (self.plan.info.description.generationTool or "").startswith("PythonFMU")

    def close(self) -> None:
        """Terminate (if initialised) and free the instance, then remove its unpacked files; never raises.

        After an error status FMI allows only freeing the instance (or resetting it): no terminate then."""
        fmu, self._fmu = self._fmu, None
        if fmu is not None and not self._fatal:
            try:
                if self._initialized and not self._errored:
                    fmu.terminate()
            except Exception:  # noqa: BLE001, S110 - freeing must go on whatever terminate says
                pass
            try:
                fmu.freeInstance()
            except Exception:  # noqa: BLE001, S110 - a failed free must not hide the error that led here
                pass
        unpacked, self._unpacked = self._unpacked, None
        if unpacked is not None:
            self._folders.release(unpacked)

    def reset(self, plan: ComponentPlan) -> None:
        """Terminate (if initialised) and fmi2Reset / fmi3Reset: the instance is then as just
        instantiated (FMI 2.0 section 2.1.6, FMI 3.0 section 2.3.1), ready for `setup_experiment`
        and a run from the start of `plan` (the same FMU and variables, its own parameter values),
        with its library, unpacked files and bound calls kept."""
        self.plan = plan
        if self._initialized:
            self._through_fmpy(self.api.name("Terminate"), None, self._instance.terminate)
        self._through_fmpy(self.api.name("Reset"), None, self._instance.reset)
        self._initialized = self._stepping = False
        self.messages.clear()

    def check(self, status: int, call: str, time: float | None, error: type[FmuError] = FmuError) -> None:
        """Raise `error` if `status` is worse than a warning or the FMU logged an error."""
        if status == 4:
            self._fatal = True
        elif status == 3:
            self._errored = True
        if status > 1 or self._error_logged:
            last = next((m for m in reversed(self.messages) if not m.startswith("[ok]")), None)
            said = f": {last.splitlines()[-1]}" if last else ""
            outcome = f"returned {STATUS.get(status, status)}" if status > 1 else "logged an error"
            raise error(self.name, call, time, f"{outcome}{said}")

    def check_step(self, status: int, t: float, h: float) -> None:
        """`check` for doStep from t by h: `SimulationEnded` if the FMU ended the simulation (its
        time is t + h if the FMU completed the step, else t), else a StepFailure for a bad status."""
        if status in (2, ENDED) and not self._error_logged:
            ended, last_time = self._step_end.query()
            if ended:
                completed = last_time is not None and last_time >= t + h - 1e-9 * h
                how = (
                    "terminateSimulation" if self.api.version == "3.0" else "fmi2Discard with fmi2Terminated"
                )
                raise SimulationEnded(self.name, self.step_name, t + h if completed else t, how)
        self.check(status, self.step_name, t, StepFailure)

    def _through_fmpy(self, call: str, time: float | None, method: Callable[..., Any], *args: Any) -> Any:
        """A one-off call through fmpy's `method` (it raises for a status worse than a warning),
        checked as every call is (an error the FMU logged fails it too); what it returns."""
        result = None
        try:
            result = method(*args)
        except FMICallException as failure:
            self.check(failure.status, call, time)
        self.check(0, call, time)
        return result

    # -- initialisation ---------------------------------------------------------------------
    def set_parameters(self) -> None:
        """Set the bound parameters and start values (before initialisation, after setupExperiment);
        FMI 3.0 structural parameters first, in configuration mode; the elements of an FMI 3.0 array
        (`K[1,2]`) together, in one call for the array."""
        info = self.plan.info
        structural = [
            (n, v) for n, v in self.plan.parameters if info.variables[n].causality == "structuralParameter"
        ]
        if structural:  # FMI 3.0: set in configuration mode, before everything they size
            self._through_fmpy(
                self.api.name("EnterConfigurationMode"), None, self._instance.enterConfigurationMode
            )
            for name, value in structural:
                self.set_value(name, value)
            self._through_fmpy(
                self.api.name("ExitConfigurationMode"), None, self._instance.exitConfigurationMode
            )
        arrays: dict[str, dict[int, Any]] = {}
        for name, value in self.plan.parameters:
            element = info.element_of(name)
            if info.variables[name].causality == "structuralParameter":
                continue
            if element is None:
                self.set_value(name, value)
            else:
                arrays.setdefault(element[0].name, {})[element[1]] = value
        for array, values in arrays.items():
            self._set_array(array, values)

    def _set_array(self, array: str, values: dict[int, Any]) -> None:
        """Set every element of `array` (`values`: row-major index -> value); refused if one is missing."""
        info = self.plan.info
        names = [n for n, (a, _) in info.elements.items() if a == array]
        if len(values) != len(names):
            bound = ", ".join(names[k] for k in sorted(values))
            raise ConfigurationError(
                f"{self.name}.{array} is an array: bind all its {len(names)} elements or none "
                f"(bound: {bound})",
                variable=f"{self.name}.{array}",
            )
        variable = info.variables[array]
        native = info.native_type(variable)
        setter = getattr(self._fmu, f"set{native}")
        ordered = [str(values[k]) if native == "String" else values[k] for k in range(len(names))]
        call = f"{self.api.name('Set' + native)}({array})"
        self._through_fmpy(call, None, setter, [variable.valueReference], ordered)

    def set_value(self, name: str, value: float | bool | str, time: float | None = None) -> None:
        """Set one variable: before initialisation whatever FMI allows then, between steps (`time`,
        the communication point) only an input or a tunable parameter. Anything else is refused
        with a ConfigurationError naming it, before the FMU sees the call."""
        refused = self.plan.info.why_not_settable(name, between_steps=self._stepping)
        if refused:
            at = "" if time is None else f" (at t = {time:.9g} s)"
            raise ConfigurationError(f"{self.name}.{name} {refused}{at}", variable=f"{self.name}.{name}")
        variable = self.plan.info.variables[name]
        native = self.plan.info.native_type(variable)
        setter = getattr(self._fmu, f"set{native}")  # fmpy's setReal, setFloat64, setBoolean, ...
        value = str(value) if native == "String" else value
        self._through_fmpy(
            f"{self.api.name('Set' + native)}({name})", time, setter, [variable.valueReference], [value]
        )

    def get_value(self, name: str, time: float | None = None) -> float | int | bool | str:
        """Read one variable through fmpy's getter of its native type (a check, not the hot path)."""
        variable = self.plan.info.variables[name]
        native = self.plan.info.native_type(variable)
        getter = getattr(self._fmu, f"get{native}")  # fmpy's getReal, getFloat64, getBoolean, ...
        call = f"{self.api.name('Get' + native)}({name})"
        return self._through_fmpy(call, time, getter, [variable.valueReference])[0]

    def setup_experiment(self, start_time: float, stop_time: float) -> None:
        """FMI 2.0's setupExperiment (FMI 1.0 and 3.0 take the times when initialisation starts)."""
        self._times = (start_time, stop_time)
        if self.api.version == "2.0":
            setup = self._instance.setupExperiment
            self._through_fmpy(
                self.api.name("SetupExperiment"), start_time, setup, self.tolerance, start_time, stop_time
            )

    def enter_initialization_mode(self, time: float) -> None:
        start, stop = self._times
        if self.api.version == "1.0":
            call = self.api.name("InitializeSlave")
            self.check(self.api.initialize_slave(self._dll, self._component, start, stop), call, time)
        else:
            enter = self._instance.enterInitializationMode
            times = (self.tolerance, start, stop) if self.api.version == "3.0" else ()
            self._through_fmpy(self.api.name("EnterInitializationMode"), time, enter, *times)
        self._initialized = True

    def exit_initialization_mode(self, time: float) -> None:
        if self.api.version != "1.0":
            exit_mode = self._instance.exitInitializationMode
            self._through_fmpy(self.api.name("ExitInitializationMode"), time, exit_mode)
        self._stepping = True

    # -- the hot path -----------------------------------------------------------------------
    # `set_calls` (the connected inputs), `get_calls` (the outputs a step reads: the connected
    # ones, all when recording), both run by `call_checked`, and `step_call` (doStep bound to the
    # instance: call it with time, step, 1; a status above 1 goes to `check_step`) let an
    # algorithm run a whole step as flat loops over bound calls.
    def get_all_outputs(self, time: float) -> None:
        """Read every output into this component's slots of the output buffers."""
        call_checked(self._all_output_calls, time)

    def set_inputs(self, time: float) -> None:
        """Write this component's slots of the input buffers to its connected inputs."""
        call_checked(self.set_calls, time)

    def do_step(self, time: float, step: float) -> None:
        status = self.step_call(time, step, 1)
        if status > 1:
            self.check_step(status, time, step)

    # -- FMU state: a step rolled back (adaptive.py), a checkpoint (checkpoint.py) -------------
    def _state_name(self, verb: str) -> str:
        """`GetFMUstate` (FMI 2.0), `GetFMUState` (FMI 3.0), ... for `verb` Get, Set, Free, Serialize."""
        return f"{verb}FMU{'state' if self.api.version == '2.0' else 'State'}"

    def get_state(self, time: float) -> Any:
        """A new FMU state; free it with `free_state`."""
        return self._through_fmpy(self.api.name(self._state_name("Get")), time, self._instance.getFMUState)

    def set_state(self, state: Any, time: float) -> None:
        self._through_fmpy(self.api.name(self._state_name("Set")), time, self._instance.setFMUState, state)

    def free_state(self, state: Any, time: float) -> None:
        """Free a state; nothing after a fatal status or once the instance is freed (FMI allows no call)."""
        if self._fmu is not None and not self._fatal:
            self._through_fmpy(self.api.name(self._state_name("Free")), time, self._fmu.freeFMUState, state)

    def serialize_state(self, time: float) -> bytes:
        """The FMU's whole state, as fmi2GetFMUstate then fmi2SerializeFMUstate give it (FMI 3.0 alike)."""
        state = Slave.get_state(self, time)  # the FMU's own, whatever a subclass keeps beside it
        try:
            call = self.api.name(self._state_name("Serialize"))
            return bytes(self._through_fmpy(call, time, self._instance.serializeFMUState, state))
        finally:
            self._instance.freeFMUState(state)

    def restore_state(self, data: bytes, time: float) -> None:
        """Deserialise `data` and set it as the FMU's state; an FMU that cannot use it logs an error
        (docs/fmu-state.md), which is raised here."""
        call = self.api.name(self._state_name("DeSerialize" if self.api.version == "2.0" else "Deserialize"))
        state = self._through_fmpy(call, time, self._instance.deserializeFMUState, data)
        try:
            Slave.set_state(self, state, time)
        finally:
            self._instance.freeFMUState(state)
