"""Jacobi with extrapolated inputs: each FMU steps from the same inputs, predicted (extrapolation.py)
from the connections' values at the last communication points instead of held from the last one."""

from __future__ import annotations

from vtol_cosim.master.algorithms import CoupledRun, Jacobi
from vtol_cosim.master.extrapolation import ExtrapolationSettings, Extrapolator, event_restarts, slot_settings
from vtol_cosim.master.routing import SignalBuffers
from vtol_cosim.plan.resolve import Plan


class ExtrapolatedJacobi(Jacobi):
    """Route the outputs at t, remember them, overwrite the inputs with their prediction, step all."""

    def __init__(self, settings: ExtrapolationSettings) -> None:
        self._settings = settings

    def buffers(self, plan: Plan) -> SignalBuffers:
        """The plain buffers, once the settings are checked against the plan (before any FMU is loaded)."""
        self._slots = slot_settings(plan, self._settings)
        self._restarts = event_restarts(plan)
        return super().buffers(plan)

    def start(self, run: CoupledRun) -> None:
        super().start(run)
        self._inputs = run.buffers.inputs["Real"]
        self.extrapolator = Extrapolator(*self._slots, self._restarts)

    def _set_inputs(self, t: float, h: float) -> None:
        self._router.route_all()
        self.extrapolator.push(t, self._inputs)
        self.extrapolator.predict(h, self._inputs)
