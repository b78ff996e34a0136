"""The ODE solvers that integrate a model-exchange FMU between events: SUNDIALS CVode, scipy's BDF.

Both take the FMU's states through `ModelCalls` (the FMI calls on ctypes double pointers, as
fmpy's CVode wrapper calls them) and offer `step(t, target) -> (state event found, time reached)`,
which leaves the states of the time reached in the FMU, and `reset(t)` after an event. CVode (BDF,
dense Newton, root finding on the event indicators) is fmpy's build, `fmpy.sundials`; where fmpy
ships no SUNDIALS for the platform, scipy's `solve_ivp` (BDF, the indicators as terminal events)
stands in. A failed FMI call inside a solver callback cannot cross ctypes (CVode) or is wrapped
by scipy: it is kept and raised from `step` as it was. An indicator exactly 0 at the start of a
step (as after a bounce) is no event there: as CVode does, its sign is taken just after the start;
and a root scipy finds is reported, as CVode reports one, where the indicator's sign has changed.
"""

from __future__ import annotations

import ctypes
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

MAX_SOLVER_STEPS = 100_000  # CVode's internal steps within one call (one step or event interval)
Pointer = Any  # a ctypes pointer to doubles


@dataclass(frozen=True)
class ModelCalls:
    """The FMI calls a solver makes: states, derivatives, indicators, nominals (pointer, count), time."""

    get_x: Callable[[Pointer, int], Any]
    set_x: Callable[[Pointer, int], Any]
    get_dx: Callable[[Pointer, int], Any]
    get_z: Callable[[Pointer, int], Any]
    get_nominals: Callable[[Pointer, int], Any]
    set_time: Callable[[float], Any]


class _NoInputs:
    """fmpy's CVode wrapper applies its input signals in the root function: the master has none."""

    def apply(self, time: float, *args: Any, **kwargs: Any) -> None:
        pass


def cvode_available() -> bool:
    """Whether fmpy ships SUNDIALS for this platform (its import loads the libraries)."""
    try:
        import fmpy.sundials  # noqa: F401
    except Exception:  # noqa: BLE001 - a missing or foreign library raises OSError or fmpy's Exception
        return False
    return True


def make_solver(
    nx: int, nz: int, calls: ModelCalls, start: float, tolerance: float, cvode: bool | None = None
):
    """CVode if fmpy has it (or `cvode` says so), else scipy's BDF."""
    use_cvode = cvode_available() if cvode is None else cvode
    return _cvode(nx, nz, calls, start, tolerance) if use_cvode else ScipySolver(nx, nz, calls, tolerance)


def _cvode(nx: int, nz: int, calls: ModelCalls, start: float, tolerance: float):
    from fmpy.sundials import CVodeSolver

    class Solver(CVodeSolver):
        """fmpy's CVode wrapper, its callbacks made safe (see the module docstring)."""

        name = "CVode"
        failure: BaseException | None = None

        def f(self, t, y, ydot, user_data):
            return self._guarded(super().f, t, y, ydot, user_data)

        def g(self, t, y, gout, user_data):
            return self._guarded(super().g, t, y, gout, user_data)

        def _guarded(self, function, *args):
            try:
                return function(*args)
            except BaseException as error:  # noqa: BLE001 - kept and raised after CVode returns
                self.failure = error
                return -1

        def step(self, t, target):
            try:
                state_event, _roots, reached = super().step(t, target)
            except Exception as error:  # noqa: BLE001 - fmpy raises plain Exceptions when CVode fails
                failure, self.failure = self.failure, None
                raise failure or RuntimeError(str(error)) from None
            return state_event, reached

    return Solver(
        nx=nx,
        nz=nz,
        get_x=calls.get_x,
        set_x=calls.set_x,
        get_dx=calls.get_dx,
        get_z=calls.get_z,
        get_nominals=calls.get_nominals,
        set_time=calls.set_time,
        input=_NoInputs(),
        startTime=start,
        relativeTolerance=tolerance,
        maxNumSteps=MAX_SOLVER_STEPS,
    )


def _pointer(array: np.ndarray) -> Pointer:
    return array.ctypes.data_as(ctypes.POINTER(ctypes.c_double))


class ScipySolver:
    """scipy's `solve_ivp` (BDF) from each step's start, the event indicators as terminal events."""

    name = "scipy BDF"

    def __init__(self, nx: int, nz: int, calls: ModelCalls, tolerance: float) -> None:
        self.nx, self.nz, self.calls, self.tolerance = nx, nz, calls, tolerance
        self.x, self.dx, self.nominal = np.zeros(nx), np.zeros(nx), np.ones(nx)
        self.z = np.zeros(nz)

    def reset(self, time: float) -> None:
        """Nothing to do: every step starts afresh from the FMU's states."""

    def _at(self, time: float, y: np.ndarray) -> None:
        self.calls.set_time(time)
        if self.nx:
            self.x[:] = y[: self.nx]
            self.calls.set_x(_pointer(self.x), self.nx)

    def _derivatives(self, time: float, y: np.ndarray) -> np.ndarray:
        self._at(time, y)
        if not self.nx:
            return np.zeros(1)  # a dummy state, as fmpy's CVode wrapper keeps for a model without one
        self.calls.get_dx(_pointer(self.dx), self.nx)
        return self.dx.copy()

    def _indicators(self, time: float, y: np.ndarray) -> np.ndarray:
        self._at(time, y)
        self.calls.get_z(_pointer(self.z), self.nz)
        return self.z.copy()

    def step(self, t: float, target: float) -> tuple[bool, float]:
        from scipy.integrate import solve_ivp

        if self.nx:
            self.calls.get_x(_pointer(self.x), self.nx)
            self.calls.get_nominals(_pointer(self.nominal), self.nx)
        y0 = self.x.copy() if self.nx else np.zeros(1)
        atol = self.tolerance * (np.abs(self.nominal) if self.nx else np.ones(1))
        start = self._indicators(t, y0) if self.nz else np.zeros(0)
        after = t + 1e-9 * max(target - t, 1e-12)  # where an indicator that starts at 0 takes its sign
        signs = (
            np.sign(self._indicators(after, y0 + (after - t) * self._derivatives(t, y0)))
            if self.nz
            else start
        )

        def event(k: int) -> Callable[[float, np.ndarray], float]:
            def crossing(time: float, y: np.ndarray) -> float:
                if start[k] == 0 and time <= after:
                    return float(signs[k])
                return float(self._indicators(time, y)[k])

            crossing.terminal = True  # type: ignore[attr-defined]
            return crossing

        solution = solve_ivp(
            self._derivatives,
            (t, target),
            y0,
            method="BDF",
            rtol=self.tolerance,
            atol=atol,
            events=[event(k) for k in range(self.nz)] or None,
            dense_output=bool(self.nz),
        )
        if solution.status < 0:
            raise RuntimeError(f"scipy BDF: {solution.message}")
        found = solution.status == 1
        reached = float(solution.t[-1])
        y = solution.y[:, -1]
        if found:
            k, root = min(
                ((k, float(times[0])) for k, times in enumerate(solution.t_events) if len(times)),
                key=lambda e: e[1],
            )
            reached, y = self._past(solution.sol, k, root, start[k] if start[k] else signs[k], target)
        self._at(reached, y)
        return found, reached

    def _past(self, dense, k: int, root: float, before: float, target: float) -> tuple[float, np.ndarray]:
        """The first time at or just after `root` where indicator k has left the sign it had (as
        CVode reports a root: its sign has changed there), and the states then."""
        delta = 1e-14 * max(1.0, abs(root))
        time = root
        while time < target:
            y = dense(time)
            if np.sign(self._indicators(time, y)[k]) != np.sign(before):
                return time, y
            time, delta = min(root + delta, target), 2 * delta
        return target, dense(target)
