"""Polynomial extrapolation of the coupled Real inputs from their values at past communication points.

An FMI 2.0 co-simulation FMU that does not declare canInterpolateInputs (ours do not) holds each
input constant over a step, so the master can give it one value per step. Order k passes a
polynomial (Lagrange form) through the input's values at the last k + 1 communication points
(k = 0, 1, 2; fewer after the start or an event) and sets its value at t + lead * h, where
`lead` is in steps: 0.5 is the middle of the step (the held value is then the input's mean over
the step to second order); a component whose outputs at t + h are computed from its inputs at t
(a sampled controller: outputs published one step late) is better fed 1.5 steps ahead, the middle
of the step in which its outputs will be used. Order 0 is the zero-order hold: the value at t.

At an event time (a release) the inputs fed by the event's component (PayloadRelease's mass and
inertia) may jump: their history restarts from the new value (their past values are replaced by
it), since a polynomial through a jump would overshoot. Every other input is continuous there
(only its derivatives may jump) and keeps its history.
Extrapolating the routed inputs equals routing extrapolated outputs, as every route is affine.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np

from vtol_cosim.errors import ConfigurationError
from vtol_cosim.plan.resolve import Plan

MAX_ORDER = 2
DEFAULT_LEAD = 0.5  # steps: the middle of the step


def lagrange_weights(times: list[float], at: float) -> np.ndarray:
    """Weights w with p(at) = sum_j w_j y_j for the polynomial p through (times[j], y_j)."""
    weights = np.ones(len(times))
    for j, tj in enumerate(times):
        for m, tm in enumerate(times):
            if m != j:
                weights[j] *= (at - tm) / (tj - tm)
    return weights


@dataclass(frozen=True)
class InputExtrapolation:
    """One input's order and lead [steps], given as 'Component.variable=ORDER[@LEAD]'."""

    name: str
    order: int
    lead: float | None = None  # None: the run's


@dataclass(frozen=True)
class ExtrapolationSettings:
    """Order and lead [steps] per run, and per input (overriding them)."""

    order: int = 0
    lead: float = DEFAULT_LEAD
    per_input: tuple[InputExtrapolation, ...] = ()

    @property
    def active(self) -> bool:
        return self.order > 0 or any(i.order > 0 for i in self.per_input)

    def check(self) -> None:
        """The orders and leads in range (the inputs' names are checked against a plan: `slot_settings`)."""
        check_order(self.order, "coupling.extrapolation.order")
        check_lead(self.lead, "coupling.extrapolation.lead")
        for given in self.per_input:
            check_order(given.order, "coupling.extrapolation.per_input")
            if given.lead is not None:
                check_lead(given.lead, "coupling.extrapolation.per_input")


def check_order(order: int, element: str) -> int:
    if isinstance(order, bool) or order not in range(MAX_ORDER + 1):
        raise ConfigurationError(f"extrapolation order must be 0, 1 or 2, not {order!r}", element=element)
    return order


def check_lead(lead: float, element: str) -> float:
    if not 0.0 <= lead <= 10.0:
        raise ConfigurationError(f"extrapolation lead must be 0 to 10 steps, not {lead!r}", element=element)
    return lead


def event_restarts(plan: Plan) -> tuple[tuple[float, np.ndarray], ...]:
    """Each event time with the Real input slots fed by its component's outputs."""
    offsets = plan.output_offsets["Real"]
    restarts = []
    for event in plan.events:
        k = plan.index(event.component)
        fed = [
            routes["Real"].target[
                (routes["Real"].source >= offsets[k]) & (routes["Real"].source < offsets[k + 1])
            ]
            for routes in plan.routes
        ]
        restarts.append((event.time, np.concatenate(fed).astype(np.intp)))
    return tuple(restarts)


def slot_settings(plan: Plan, settings: ExtrapolationSettings) -> tuple[np.ndarray, np.ndarray]:
    """The order and lead of each slot of the Real input buffer: the run's or the input's own."""
    orders = np.full(
        plan.input_offsets["Real"][-1], check_order(settings.order, "coupling.extrapolation.order")
    )
    leads = np.full(len(orders), check_lead(settings.lead, "coupling.extrapolation.lead"))
    slots = {
        f"{c.name}.{n}": plan.input_offsets["Real"][k] + i
        for k, c in enumerate(plan.components)
        for i, n in enumerate(c.inputs["Real"])
    }
    for given in settings.per_input:
        if given.name not in slots:
            raise ConfigurationError(
                f"{given.name!r} is not a connected Real input (Component.variable)",
                element="coupling.extrapolation.per_input",
            )
        orders[slots[given.name]] = check_order(given.order, "coupling.extrapolation.per_input")
        if given.lead is not None:
            leads[slots[given.name]] = check_lead(given.lead, "coupling.extrapolation.per_input")
    return orders, leads


@dataclass
class Extrapolator:
    """The history of one buffer of Real inputs and its polynomial prediction.

    `orders`, `leads`: each slot's order and lead [steps]; `restarts`: event times, each with the
    slots whose history restarts there.
    """

    orders: np.ndarray
    leads: np.ndarray
    restarts: tuple[tuple[float, np.ndarray], ...] = ()
    _times: deque = field(default_factory=lambda: deque(maxlen=MAX_ORDER + 1))
    _values: deque = field(default_factory=lambda: deque(maxlen=MAX_ORDER + 1))

    def __post_init__(self) -> None:
        pairs = sorted({(int(k), float(lead)) for k, lead in zip(self.orders, self.leads) if k > 0})
        self._groups = [
            (k, lead, np.flatnonzero((self.orders == k) & (self.leads == lead))) for k, lead in pairs
        ]

    def push(self, t: float, values: np.ndarray) -> None:
        """Remember the (routed, not extrapolated) inputs at communication point t."""
        if self._times:
            for event, slots in self.restarts:
                if self._times[-1] < event <= t:
                    for past in self._values:
                        past[slots] = values[slots]
        self._times.append(t)
        self._values.append(values.copy())

    def predict(self, h: float, out: np.ndarray) -> None:
        """Write into `out` each slot's polynomial of its order through the newest points, at its
        lead: t + lead * h, t the newest point (order 0 slots are left alone)."""
        for k, lead, slots in self._groups:
            self._polynomial(k, slots, self._times[-1] + lead * h, out)

    def evaluate(self, at: float, out: np.ndarray) -> None:
        """Write into `out` every slot's polynomial of its order at time `at` (order 0: the newest value)."""
        out[:] = self._values[-1]
        for k, _, slots in self._groups:
            self._polynomial(k, slots, at, out)

    def jumps(self, t0: float, t1: float) -> np.ndarray:
        """The slots that restart at an event in (t0, t1]."""
        hit = [slots for event, slots in self.restarts if t0 < event <= t1]
        return np.concatenate(hit) if hit else np.zeros(0, dtype=np.intp)

    def _polynomial(self, k: int, slots: np.ndarray, at: float, out: np.ndarray) -> None:
        use = min(k, len(self._times) - 1)
        if use == 0:
            return
        times = [self._times[-1 - j] for j in range(use + 1)]
        weights = lagrange_weights(times, at)
        value = weights[0] * self._values[-1][slots]
        for j in range(1, use + 1):
            value += weights[j] * self._values[-1 - j][slots]
        out[slots] = value

    def state(self) -> tuple[tuple[float, ...], tuple[np.ndarray, ...]]:
        """The history, to restore after a rejected step (adaptive.py)."""
        return tuple(self._times), tuple(v.copy() for v in self._values)

    def restore(self, saved: tuple[tuple[float, ...], tuple[np.ndarray, ...]]) -> None:
        self._times.clear()
        self._values.clear()
        self._times.extend(saved[0])
        self._values.extend(saved[1])
