"""`FmuModel`: what every vtol-cosim FMU is, whatever its FMI version.

A wrapper's behaviour (its `VARIABLES`, how it builds its core and steps it) is written once, on
`FmuModel`; `VtolSlave` (FMI 2.0, pythonfmu) and `Vtol3Slave` (FMI 3.0, pythonfmu3) render it to
their standard. This class registers the variables as plain attributes, answers get/set through
accessors cached per list of value references (the libraries' defaults go through a lambda per
variable), and keeps Python exceptions out of the FMI calls.

Get/set are on every step's path: a master asks for the same value references each step, so the
first call with a list checks its types and caches an `operator.attrgetter` (get) or the tuple of
names (set, one `__dict__.update`); a call with the same list as the last one of its kind is one
list comparison and one C-level pass. pythonfmu and pythonfmu3 read the values back with
`PyList_GetItem`, so a get returns a list. The accessors carry the FMI 2.0 (and SSP 1.0) type names,
Real, Integer and Boolean; FMI 3.0 calls them Float64, Int32 and Boolean.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from operator import attrgetter
from typing import Any, ClassVar

from . import fmu_state
from .host_exit import keep_exit_from_freed_memory
from .variables import TYPE_NAMES, Var

VERSION = "0.1.0"


class FmuModel:
    """Base of every FMU's behaviour: subclasses set `VARIABLES` and `DESCRIPTION`, build their
    physics core in `exit_initialization_mode` and copy scalars in and out in `do_step`.

    Outputs are written only in `do_step` (and initialisation), so no output depends directly on an
    input at the same instant: the modelDescription says so with empty `dependencies`.

    No Python exception may leave a callback: pythonfmu 0.7 turns one into fmi2Fatal after
    releasing the GIL twice, which corrupts the host process. So every lifecycle method of a
    subclass is guarded: an exception is logged with status error (naming the FMU, the call, the
    time and the cause) and remembered; `do_step` then returns False, which pythonfmu and pythonfmu3
    report as Discard. A master watching the log (ours does) stops at the first error message; any
    other master stops at the discarded step. Either way the instance can still be freed.

    FMU state (get/set/serialise) is a deep copy of every attribute not set up here as structure:
    whatever a subclass or its core adds is captured without being listed (fmu_state.py,
    docs/fmu-state.md). pythonfmu and pythonfmu3 call the same four hooks.

    The FMI binding (a subclass that also derives from the library's slave class) implements
    `_register` and `_declare_model` and sets `ERROR_STATUS`.
    """

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        for name in _LIFECYCLE:
            if name in cls.__dict__:
                setattr(cls, name, _guarded(name, cls.__dict__[name]))
        # setters write the instance __dict__ directly: no variable may be a class-level descriptor
        shadowed = [v.name for v in cls.VARIABLES if hasattr(getattr(cls, v.name, None), "__set__")]
        if shadowed:
            raise TypeError(f"{cls.__name__}: variables {shadowed} are shadowed by class attributes")

    VARIABLES: ClassVar[tuple[Var, ...]] = ()
    DESCRIPTION: ClassVar[str] = ""
    STOP_TIME: ClassVar[float] = 300.0
    STEP_SIZE: ClassVar[float] = 0.01
    ERROR_STATUS: ClassVar[Any] = None  # the binding's status "error" for `log`
    START_TIME_MATTERS: ClassVar[bool] = False  # True if the outputs at initialisation depend on it

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        keep_exit_from_freed_memory(getattr(self, "resources", None), type(self).__name__)
        self.description = self.DESCRIPTION
        self.author = "vtol-cosim developers"
        self.version = VERSION
        self.license = "BSD-2-Clause"
        self._failure: str | None = None
        interface = self.interface_variables()
        self._names = [var.name for var in interface]
        self._vrs_of_type: dict[str, frozenset[int]] = {
            type_name: frozenset(i for i, v in enumerate(interface) if v.type_name == type_name)
            for type_name in TYPE_NAMES
        }
        self._getters: dict[str, dict[tuple[int, ...], Callable[[Any], tuple[Any, ...]]]] = {
            type_name: {} for type_name in TYPE_NAMES
        }
        self._setters: dict[str, dict[tuple[int, ...], tuple[str, ...]]] = {
            type_name: {} for type_name in TYPE_NAMES
        }
        for type_name in TYPE_NAMES:  # the value references asked for last, per type, and their accessors
            for what in ("get_vrs", "getter", "set_vrs", "names"):
                setattr(self, _last(type_name, what), None)
        self._refresh_on_set = False
        for var in interface:  # value reference = position in the interface
            setattr(self, var.name, var.start)
            self._register(var)
        self._declare_model()
        # what exists now, less the values and flags that evolve, is structure, not FMU state
        self._structure = frozenset(vars(self)) - set(self._names) - _BASE_STATE | {"_structure"}

    # -- the binding's part -------------------------------------------------------------------
    def interface_variables(self) -> tuple[Var, ...]:
        """The variables the FMU declares, in value-reference order: `VARIABLES` (a binding may add
        what its standard requires)."""
        return self.VARIABLES

    def _register(self, var: Var) -> None:
        """Declare `var` to the FMI library (its value reference is the next free one)."""
        raise NotImplementedError

    def _declare_model(self) -> None:
        """Declare what the modelDescription says besides the variables (default experiment, units)."""
        raise NotImplementedError

    # -- helpers for subclasses -------------------------------------------------------------
    def parameter_values(self) -> dict[str, Any]:
        """Current values of all parameters, by name (they arrive from the master after `__init__`)."""
        return {v.name: getattr(self, v.name) for v in self.VARIABLES if v.causality == "parameter"}

    def refresh_after_set(self) -> None:
        """Called after every set while `_refresh_on_set` is true (until a subclass has built its
        core): subclasses override it to show the outputs the values set so far give."""

    # -- fast value access --------------------------------------------------------------------
    def _check(self, vrs: tuple[int, ...], type_name: str, call: str) -> bool:
        """True if every value reference names a variable of `type_name`; else log an error.

        A get of the wrong type (FMI 2.0 section 2.1.3: an error of that call) is logged with
        status error and answered with NaN, 0 or false; it leaves the instance as it was, since it
        changed nothing. pythonfmu 0.7 cannot return fmi2Error from a getter (it answers fmi2OK
        whenever the Python method returns; an exception becomes fmi2Fatal and frees the
        instance), so the logged error is the signal (docs/interop.md). A set of the wrong type
        drops the values, so the next `do_step` is discarded: the FMU would step on inputs the
        master did not mean.
        """
        if self._vrs_of_type[type_name].issuperset(vrs):
            return True
        bad = sorted(set(vrs) - self._vrs_of_type[type_name])
        message = f"a {call} of {type_name} values: value references {bad} are not of type {type_name}"
        if call == "get":
            self.log(message, self.ERROR_STATUS)
        else:
            self._fail(message)
        return False

    def _fail(self, message: str) -> None:
        """Log an error for the master and remember it: the next `do_step` is discarded."""
        self._failure = self._failure or message
        self.log(message, self.ERROR_STATUS)

    def _getter(self, vrs: list[int], type_name: str) -> Callable[[Any], tuple[Any, ...]] | None:
        """The reader of these value references (a tuple of values), cached and remembered as the
        last one; None if one is not of `type_name` (an error is then logged, nothing else)."""
        key = tuple(vrs)
        getter = self._getters[type_name].get(key)
        if getter is None:
            if not self._check(key, type_name, "get"):
                return None
            names = [self._names[vr] for vr in key]
            getter = attrgetter(*names) if len(names) > 1 else _few_getter(names)
            self._getters[type_name][key] = getter
        setattr(self, _last(type_name, "get_vrs"), list(vrs))
        setattr(self, _last(type_name, "getter"), getter)
        return getter

    def _setter(self, vrs: list[int], type_name: str) -> tuple[str, ...] | None:
        """The names of these value references, cached and remembered as the last ones; None if
        one is not of `type_name` (an error is then logged)."""
        key = tuple(vrs)
        names = self._setters[type_name].get(key)
        if names is None:
            if not self._check(key, type_name, "set"):
                return None
            names = self._setters[type_name][key] = tuple(self._names[vr] for vr in key)
        setattr(self, _last(type_name, "set_vrs"), list(vrs))
        setattr(self, _last(type_name, "names"), names)
        return names

    def get_real(self, vrs: list[int]) -> list[float]:
        if vrs == self._last_real_get_vrs:
            return list(self._last_real_getter(self))
        getter = self._getter(vrs, "Real")
        return [math.nan] * len(vrs) if getter is None else list(getter(self))

    def set_real(self, vrs: list[int], values: list[float]) -> None:
        if vrs == self._last_real_set_vrs:
            self.__dict__.update(zip(self._last_real_names, values))
        else:
            names = self._setter(vrs, "Real")
            if names is None:
                return
            self.__dict__.update(zip(names, values))
        if self._refresh_on_set:
            self.refresh_after_set()

    def get_integer(self, vrs: list[int]) -> list[int]:
        getter = (
            self._last_integer_getter if vrs == self._last_integer_get_vrs else self._getter(vrs, "Integer")
        )
        return [0] * len(vrs) if getter is None else [int(value) for value in getter(self)]

    def set_integer(self, vrs: list[int], values: list[int]) -> None:
        names = (
            self._last_integer_names if vrs == self._last_integer_set_vrs else self._setter(vrs, "Integer")
        )
        if names is not None:
            self.__dict__.update(zip(names, map(int, values)))
            if self._refresh_on_set:
                self.refresh_after_set()

    def get_boolean(self, vrs: list[int]) -> list[bool]:
        getter = (
            self._last_boolean_getter if vrs == self._last_boolean_get_vrs else self._getter(vrs, "Boolean")
        )
        return [False] * len(vrs) if getter is None else [bool(value) for value in getter(self)]

    def set_boolean(self, vrs: list[int], values: list[bool]) -> None:
        names = (
            self._last_boolean_names if vrs == self._last_boolean_set_vrs else self._setter(vrs, "Boolean")
        )
        if names is not None:
            self.__dict__.update(zip(names, map(bool, values)))
            if self._refresh_on_set:
                self.refresh_after_set()

    # -- FMU state (canGetAndSetFMUstate, canSerializeFMUstate) -------------------------------
    def _get_fmu_state(self) -> dict[str, Any]:
        return fmu_state.snapshot(self, self._structure)

    def _set_fmu_state(self, state: Any) -> None:
        if isinstance(state, fmu_state.InvalidState):
            self._fail(f"{type(self).__name__}: {state.reason}")
        elif not isinstance(state, dict):
            self._fail(f"{type(self).__name__}: an FMU state must come from this FMU's GetFMUState")
        else:
            fmu_state.restore(self, state)

    @classmethod
    def _fmu_state_to_bytes(cls, state: Any) -> bytes:
        return fmu_state.to_bytes(cls.__name__, VERSION, state)

    @classmethod
    def _fmu_state_from_bytes(cls, data: bytes) -> Any:
        return fmu_state.from_bytes(cls.__name__, VERSION, data)


_BASE_STATE = frozenset({"_failure", "_refresh_on_set"})  # set here, changed by the life cycle
_LIFECYCLE = (
    "setup_experiment",
    "enter_initialization_mode",
    "exit_initialization_mode",
    "do_step",
    "terminate",
)


def _last(type_name: str, what: str) -> str:
    """Attribute holding the last value references (or their accessor) of a type: `_last_real_getter`."""
    return f"_last_{type_name.lower()}_{what}"


def _few_getter(names: list[str]) -> Callable[[Any], tuple[Any, ...]]:
    """A reader of zero or one attribute that, like attrgetter of several, gives a tuple."""

    def get(instance: Any) -> tuple[Any, ...]:
        return tuple(getattr(instance, name) for name in names)

    return get


def _guarded(name: str, method: Callable[..., Any]) -> Callable[..., Any]:
    """Wrap a lifecycle method so that an exception becomes a logged, remembered error.

    A guarded `do_step` returns False (Discard) on its own exception and, without running, after an
    earlier failure: the core may never have been built.
    """
    if name == "do_step":

        @functools.wraps(method)
        def guarded_step(self: FmuModel, current_time: float, step_size: float) -> bool:
            if self._failure is None:
                try:
                    return method(self, current_time, step_size)
                except Exception as error:  # noqa: BLE001 - must reach the master as a status
                    self._fail(
                        f"{type(self).__name__} failed in the step from t = {current_time:.9g} s: {error}"
                    )
            return False

        return guarded_step

    @functools.wraps(method)
    def guarded_call(self: FmuModel, *args: Any) -> None:
        try:
            method(self, *args)
        except Exception as error:  # noqa: BLE001 - must reach the master as a status
            self._fail(f"{type(self).__name__} failed in {name}: {error}")

    return guarded_call
