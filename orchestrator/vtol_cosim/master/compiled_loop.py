"""Jacobi steps flown by compiled code (step_kernel.c), many communication points per call.

A Jacobi step in Python costs about ten microseconds of the master's own work besides the FMUs'
(a ctypes call per get, set and doStep, the routing, the finite check, the recorder's row): a
third of a 300 s flight of our five FMUs. The compiled loop makes the same calls in the same
order on the same buffers (the signal buffers, the recorder's blocks), so the results are the
same to the bit; what stays in Python is everything but the plain step: a status worse than a
warning or a non-finite output stops the loop at that point, and the Python kernel finishes it
(`FlatStep.finish`), where every status is handled as always.

It flies a run when every slave is FMI 2.0 co-simulation with its values in the buffers (no
staging, no Strings: slave.py `NativeCalls`), the algorithm is plain Jacobi (`compiled_kernel`),
no connection has a mapping table, no observer wants every point, and the library was built
(pyproject.toml builds it where a C compiler is found; without one the Python loop flies, with
the same results). The loop is a C library loaded with ctypes, not a Python extension: it uses no
Python API, so it needs no Python headers to build.
"""

from __future__ import annotations

import ctypes
import importlib.machinery
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

if TYPE_CHECKING:
    from vtol_cosim.master.algorithms import FlatStep, StepTimings
    from vtol_cosim.master.routing import Router, SignalBuffers
    from vtol_cosim.master.slave import NativeCall, Slave
    from vtol_cosim.outputs.recorders import Recorder

LIBRARY_STEM = "_step_kernel"
MAX_CHUNK = 256  # points of one call
DONE, STATUS, NOT_FINITE = 0, 1, 2  # what vk_fly returns
_COPY_REAL, _AFFINE_REAL, _COPY_INT32 = 0, 1, 2
_P, _SIZE = ctypes.c_void_p, ctypes.c_size_t


class _Call(ctypes.Structure):
    _fields_ = (("function", _P), ("component", _P), ("references", _P), ("count", _SIZE), ("values", _P))


class _Routes(ctypes.Structure):
    _fields_ = (
        ("kind", ctypes.c_int),
        ("outputs", _P),
        ("inputs", _P),
        ("source", _P),
        ("target", _P),
        ("factor", _P),
        ("offset", _P),
        ("count", _SIZE),
    )


class _Copy(ctypes.Structure):
    _fields_ = (("source", _P), ("gather", _P), ("count", _SIZE), ("item", _SIZE), ("block", _P))


class _Plan(ctypes.Structure):
    _fields_ = (
        ("routes", _P),
        ("n_routes", ctypes.c_int),
        ("calls", _P),
        ("n_sets", ctypes.c_int),
        ("n_steps", ctypes.c_int),
        ("n_gets", ctypes.c_int),
        ("real_outputs", _P),
        ("n_real_outputs", _SIZE),
        ("copies", _P),
        ("n_copies", ctypes.c_int),
        ("times", _P),
        ("written", _P),
    )


class _Outcome(ctypes.Structure):
    _fields_ = (
        ("points", ctypes.c_int),
        ("call", ctypes.c_int),
        ("status", ctypes.c_int),
        ("fmi_seconds", ctypes.c_double),
        ("routing_seconds", ctypes.c_double),
    )


class Flown(NamedTuple):
    """How a call of the loop ended: `code` DONE, STATUS (call `call` of the point after the
    `points` completed returned `status`) or NOT_FINITE (that point's outputs are not all finite)."""

    code: int
    points: int
    call: int
    status: int


def library_path() -> Path | None:
    """The built library beside this module (an extension's file name, as setuptools builds it)."""
    here = Path(__file__).parent
    for suffix in importlib.machinery.EXTENSION_SUFFIXES:
        path = here / f"{LIBRARY_STEM}{suffix}"
        if path.is_file():
            return path
    return None


def _address(array: np.ndarray) -> int:
    return int(array.ctypes.data)


class CompiledLoop:
    """The compiled Jacobi loop over one run's slaves, buffers and recorder; `fly` flies points."""

    def __init__(
        self,
        library: ctypes.CDLL,
        kernel: FlatStep,
        routes: tuple,
        calls: list[NativeCall],
        counts: tuple[int, int, int],
        buffers: SignalBuffers,
        recorder: Recorder,
    ) -> None:
        self.kernel = kernel
        self._keep: list[Any] = []  # every array the C structures point into
        route_rows = [self._routes(*route) for route in routes]
        self._routes_array = (_Routes * max(1, len(route_rows)))(*route_rows)
        self._calls = (_Call * len(calls))(*[_Call(*call) for call in calls])
        times, blocks = recorder.blocks
        copies = [self._copy(block, source, gather) for block, source, gather in blocks]
        self._copies = (_Copy * max(1, len(copies)))(*copies)
        real = buffers.outputs["Real"]
        self._keep.extend([real, times, recorder.written])
        self._plan = _Plan(
            ctypes.addressof(self._routes_array),
            len(route_rows),
            ctypes.addressof(self._calls),
            *counts,
            _address(real),
            len(real),
            ctypes.addressof(self._copies),
            len(copies),
            _address(times),
            _address(recorder.written),
        )
        self._outcome = _Outcome()
        self._points = np.zeros(MAX_CHUNK)
        self._points_address = _address(self._points)
        fly = library.vk_fly
        fly.restype = ctypes.c_int
        fly.argtypes = (_P, ctypes.c_double, _P, ctypes.c_int, ctypes.c_int, _P)
        self._fly = fly
        self._plan_address, self._outcome_address = (
            ctypes.addressof(self._plan),
            ctypes.addressof(self._outcome),
        )

    @classmethod
    def build(
        cls,
        kernel: FlatStep | None,
        slaves: list[Slave],
        router: Router,
        buffers: SignalBuffers,
        recorder: Recorder,
    ) -> CompiledLoop | None:
        """The loop for this run, or None where it cannot fly it (see the module docstring)."""
        path = library_path()
        routes = router.flat_routes
        found = [getattr(slave, "native", None) for slave in slaves]
        natives = [native for native in found if native is not None]
        if kernel is None or path is None or routes is None or len(natives) != len(slaves):
            return None
        sets = [call for native in natives for call in native.sets]
        steps = [native.step for native in natives]
        gets = [call for native in natives for call in native.gets]
        if len(sets) != len(kernel.sets) or len(steps) != len(kernel.steps) or len(gets) != len(kernel.gets):
            return None
        holds_gil = all(native.holds_gil for native in natives)
        library = (ctypes.PyDLL if holds_gil else ctypes.CDLL)(str(path))
        return cls(
            library,
            kernel,
            routes,
            [*sets, *steps, *gets],
            (len(sets), len(steps), len(gets)),
            buffers,
            recorder,
        )

    def _routes(
        self,
        outputs: np.ndarray,
        inputs: np.ndarray,
        source: np.ndarray,
        target: np.ndarray,
        factor: np.ndarray | None,
        offset: np.ndarray,
    ) -> _Routes:
        arrays = [np.ascontiguousarray(source, np.intp), np.ascontiguousarray(target, np.intp)]
        if outputs.dtype == np.float64:
            kind = _COPY_REAL if factor is None else _AFFINE_REAL
            scales = (
                [np.ascontiguousarray(a, np.float64) for a in (factor, offset)] if factor is not None else []
            )
        else:
            kind, scales = _COPY_INT32, []
        self._keep.extend([outputs, inputs, *arrays, *scales])
        factor_at, offset_at = (_address(scales[0]), _address(scales[1])) if scales else (None, None)
        return _Routes(
            kind,
            _address(outputs),
            _address(inputs),
            *map(_address, arrays),
            factor_at,
            offset_at,
            len(arrays[0]),
        )

    def _copy(self, block: np.ndarray, source: np.ndarray, gather: np.ndarray | None) -> _Copy:
        indices = None if gather is None else np.ascontiguousarray(gather, np.intp)
        self._keep.extend([block, source, indices])
        count = block.shape[1]
        return _Copy(
            _address(source),
            None if indices is None else _address(indices),
            count,
            block.dtype.itemsize,
            _address(block),
        )

    def fly(self, t: float, points: list[float], first_row: int, timings: StepTimings) -> Flown:
        """Fly from t through `points`, recording point p in the recorder's row first_row + p (no
        recording if first_row < 0); the time it took goes to `timings`."""
        count = len(points)
        if count > MAX_CHUNK:
            raise ValueError(f"at most {MAX_CHUNK} points a call, not {count}")
        self._points[:count] = (
            points  # one array for every call: a ctypes array type per length is cached forever
        )
        code = self._fly(self._plan_address, t, self._points_address, count, first_row, self._outcome_address)
        outcome = self._outcome
        timings.fmi += outcome.fmi_seconds
        timings.routing += outcome.routing_seconds
        return Flown(code, outcome.points, outcome.call, outcome.status)
