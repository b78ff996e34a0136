"""The physics floor: the five cores of the system stepped in one plain Python loop, without FMI.

What a co-simulation of our FMUs cannot beat: the same cores (`vtol_physics`), the same parameters
(the FMU defaults plus the scenario's bindings, read from the plan), the same time grid (event
times included) and the same Jacobi coupling as our master (every component steps from the
outputs at t, zero-order hold), with nothing else: no FMI, no wrappers, no routing, no recording.
Each call mirrors what its FMU wrapper does with the values the master gives it, down to
`t + h` for the time after a step, so the floor flies the very same flight: `fly` can return the
Plant's outputs and `tests/performance/test_floor.py` holds them bit-identical to our Jacobi run.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, fields

from vtol_cosim.master.execution import TimeGrid, event_points
from vtol_cosim.plan.resolve import Plan
from vtol_physics.airframe import Airframe, AirframeParameters
from vtol_physics.controller import Controller, ControllerParameters
from vtol_physics.dryden import DrydenParameters, DrydenTurbulence
from vtol_physics.stores import PayloadReleaseParameters, Stores
from vtol_physics.trajectory import Trajectory, TrajectoryParameters

PLANT_OUTPUTS = ("x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi", "p", "q", "r", "speed")
_PARAMETERS = {
    "Trajectory": TrajectoryParameters,
    "PayloadRelease": PayloadReleaseParameters,
    "Controller": ControllerParameters,
    "Wind": DrydenParameters,
    "Plant": AirframeParameters,
}


@dataclass(frozen=True)
class CoreParameters:
    """The parameters of the five cores for one scenario."""

    trajectory: TrajectoryParameters
    stores: PayloadReleaseParameters
    controller: ControllerParameters
    wind: DrydenParameters
    plant: AirframeParameters


def core_parameters(plan: Plan) -> CoreParameters:
    """The cores' parameters from the plan: FMU defaults (= the cores' defaults) and the bindings."""
    by_component = {}
    for component in plan.components:
        cls = _PARAMETERS[component.name]
        names = {f.name for f in fields(cls)}
        by_component[component.name] = cls(**{n: v for n, v in component.parameters if n in names})
    return CoreParameters(
        by_component["Trajectory"],
        by_component["PayloadRelease"],
        by_component["Controller"],
        by_component["Wind"],
        by_component["Plant"],
    )


def communication_points(plan: Plan, grid: TimeGrid) -> list[float]:
    """Every communication point after the start, as our master steps: grid points and event times."""
    events = event_points(plan, grid)
    points, next_event = [], 0
    for n in range(grid.steps):
        t_next = grid.point(n + 1)
        while next_event < len(events) and events[next_event] < t_next:
            points.append(events[next_event])
            next_event += 1
        points.append(t_next)
    return points


def fly(
    params: CoreParameters,
    start: float,
    points: list[float],
    record: Callable[[float, object], None] | None = None,
) -> float:
    """Fly from `start` through the communication `points` [s]; returns the wall time [s] of the
    whole flight (the cores' construction included). `record(t, plant_state)` is called at every
    point when given (for checks; the floor itself records nothing)."""
    started = time.perf_counter()
    trajectory, stores = Trajectory(params.trajectory), Stores(params.stores)
    controller, airframe = Controller(params.controller), Airframe(params.plant)
    state = airframe.state
    ref, phase = trajectory.at(start), stores.at(start)
    control = controller.reset(start, state, ref)
    wind = DrydenTurbulence(params.wind, state.z, state.speed)
    if record is not None:
        record(start, state)
    t = start
    for t_next in points:
        h = t_next - t
        wind_at_t = (wind.wind_x, wind.wind_y, wind.wind_z)
        new_control = controller.update(t, h, state, ref)
        wind.advance_to(t + h - start, state.z, state.speed)  # as the Wind FMU's do_step
        state = airframe.step(
            h,
            omega=control[:4],
            mass=phase.mass,
            inertia=phase.inertia,
            wind=wind_at_t,
            com=(phase.com_x, phase.com_y, phase.com_z),
        )
        ref, phase, control = trajectory.at(t + h), stores.at(t + h), new_control
        t = t_next
        if record is not None:
            record(t, state)
    return time.perf_counter() - started
