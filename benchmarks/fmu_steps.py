"""Cost of one do_step of each FMU wrapper, in this process and without the FMI layer.

    python benchmarks/fmu_steps.py             # 20 000 steps each, best of 5 repeats
    python benchmarks/fmu_steps.py --steps 5000 --repeat 3

Each wrapper class is instantiated as pythonfmu would, initialised with its defaults and stepped
at h = 10 ms from inputs of a hovering aircraft at 30 m (the Plant airborne at its hover rotor
speed, the Controller a few centimetres off its reference, the Wind at 30 m and 5 m/s), so every
core does its real work. Printed: microseconds per step (best repeat: the least disturbed by the
rest of the machine) against the target each wrapper was written to. What the FMI layer adds
per call, and a whole co-simulation step, are in benchmarks/run_time.py (docs/performance.md).
"""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Callable
from dataclasses import dataclass

from vtol_fmi import VtolSlave
from vtol_fmus.vtol_controller import Controller
from vtol_fmus.vtol_payload_release import PayloadRelease
from vtol_fmus.vtol_plant import Plant
from vtol_fmus.vtol_trajectory import Trajectory
from vtol_fmus.vtol_wind import Wind

H = 0.01
HOVER_ALTITUDE = 30.0


@dataclass(frozen=True)
class Case:
    """One wrapper, how to put it in hover, and the do_step cost it was written to [us]."""

    name: str
    make: Callable[[], VtolSlave]
    target_us: float


def _plant() -> VtolSlave:
    plant = Plant(instance_name="bench")
    plant.z0 = HOVER_ALTITUDE
    hover = math.sqrt(plant.mass * plant.g / (4.0 * plant.k_lift))
    plant.omega1 = plant.omega2 = plant.omega3 = plant.omega4 = hover
    return plant


def _controller() -> VtolSlave:
    controller = Controller(instance_name="bench")
    controller.z, controller.z_ref, controller.x = HOVER_ALTITUDE - 0.05, HOVER_ALTITUDE, 0.03
    return controller


def _wind() -> VtolSlave:
    wind = Wind(instance_name="bench")
    wind.altitude, wind.airspeed = HOVER_ALTITUDE, 5.0
    return wind


CASES = (
    Case("Plant", _plant, 20.0),
    Case("Controller", _controller, 20.0),
    Case("Wind", _wind, 10.0),
    Case("Trajectory", lambda: Trajectory(instance_name="bench"), 5.0),
    Case("PayloadRelease", lambda: PayloadRelease(instance_name="bench"), 5.0),
)


def step_cost(case: Case, steps: int) -> float:
    """Seconds per do_step of a freshly initialised wrapper over `steps` steps."""
    slave = case.make()
    slave.setup_experiment(0.0, None, None)
    slave.enter_initialization_mode()
    slave.exit_initialization_mode()
    do_step = slave.do_step
    started = time.perf_counter()
    for n in range(steps):
        if not do_step(n * H, H):
            raise RuntimeError(f"{case.name}.do_step failed at step {n}")
    return (time.perf_counter() - started) / steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20000)
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    print(
        f"do_step of each wrapper in-process, h = {H * 1e3:g} ms, best of {args.repeat} x {args.steps} steps"
    )
    print("| wrapper | do_step [us] | target [us] | met |")
    print("|---|---|---|---|")
    for case in CASES:
        cost = min(step_cost(case, args.steps) for _ in range(args.repeat)) * 1e6
        print(
            f"| {case.name} | {cost:.2f} | {case.target_us:g} | {'yes' if cost <= case.target_us else 'no'} |"
        )


if __name__ == "__main__":
    main()
