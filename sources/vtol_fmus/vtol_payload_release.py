"""PayloadRelease FMU: the thin pythonfmu wrapper around `vtol_physics.stores.Stores`."""

from __future__ import annotations

from dataclasses import fields
from typing import Any

from vtol_fmi import POSITIVE, CoreModel, Var, VtolSlave, real
from vtol_physics.stores import PayloadReleaseParameters, StorePhase, Stores

_DEFAULTS = PayloadReleaseParameters()
_FIRST_PHASE = Stores(_DEFAULTS).phase(True, True)

DESCRIPTION = (
    "Mass, inertia and centre of mass of the VTOL UAV and its two stores (Table 1, Eq. 21) in each release "
    "phase: both attached, one attached, none. A store is gone from the first communication point at or "
    "after its release time (a time past the stop time: never). Inertia entries are those of the matrix "
    "as printed in Eq. 21 (off-diagonal entries are minus the products of inertia), about the current CoM, "
    "body axes x forward, y left, z up; the right store alone mirrors the tabulated left-store phase "
    "(Ixy and Iyz change sign); the CoM offset is 0 in this, the paper's model (tensors about the CoM, "
    "rotors symmetric about it). from_geometry = true: inertia by the parallel-axis theorem from the store "
    "geometry and the CoM offset from the rotor-cross centre (the CoM with both stores) that it implies "
    "(docs/stores.md)."
)

_PARAMETER_TEXT = {
    "t_release_right": (
        "s",
        "Release time of the right store (body -y); past the stop time: never. Tunable while the store is "
        "attached, to a time after the current one",
    ),
    "t_release_left": (
        "s",
        "Release time of the left store (body +y); past the stop time: never. Tunable while the store is "
        "attached, to a time after the current one",
    ),
    "m_uav": ("kg", "Mass of the aircraft without stores (Table 1)"),
    "m_missile_left": ("kg", "Mass of the left store (Table 1, m_lm)"),
    "m_missile_right": ("kg", "Mass of the right store (Table 1, m_rm)"),
    "from_geometry": (
        "1",
        (
            "false: the paper's model, inertia from Eq. 21 as tabulated and CoM offset 0; "
            "true: inertia by the parallel-axis theorem about the current CoM and the CoM "
            "offset, both from the bare airframe and the store geometry"
        ),
    ),
    "bare_Ixx": ("kg.m2", "Bare airframe (no stores) inertia matrix entry (x,x) about its CoM, body axes"),
    "bare_Iyy": ("kg.m2", "Bare airframe inertia matrix entry (y,y) about its CoM, body axes"),
    "bare_Izz": ("kg.m2", "Bare airframe inertia matrix entry (z,z) about its CoM, body axes"),
    "bare_Ixz": (
        "kg.m2",
        (
            "Bare airframe inertia matrix entry (x,z) (minus the product of inertia) about its CoM, "
            "body axes; Ixy = Iyz = 0 by symmetry about the xz plane"
        ),
    ),
    "store_x": (
        "m",
        "Left store CoM relative to the bare airframe's CoM, body x (forward); right store: same",
    ),
    "store_y": (
        "m",
        "Left store CoM relative to the bare airframe's CoM, body y (left); right store at -store_y",
    ),
    "store_z": ("m", "Left store CoM relative to the bare airframe's CoM, body z (up); right store: same"),
    "store_Ixx": ("kg.m2", "Moment of inertia of each store about its own CoM, body x"),
    "store_Iyy": ("kg.m2", "Moment of inertia of each store about its own CoM, body y"),
    "store_Izz": ("kg.m2", "Moment of inertia of each store about its own CoM, body z"),
}
# The bare moments must also make a positive definite matrix with bare_Ixz, and no store moment may
# exceed the sum of the other two: conditions between parameters, which no bound can say.
_TUNABLE = ("t_release_left", "t_release_right")  # in Stores.attached's order
_MINIMUM = {
    "m_uav": POSITIVE,
    "m_missile_left": 0.0,
    "m_missile_right": 0.0,
    "bare_Ixx": POSITIVE,
    "bare_Iyy": POSITIVE,
    "bare_Izz": POSITIVE,
    "store_Ixx": 0.0,
    "store_Iyy": 0.0,
    "store_Izz": 0.0,
}

_INERTIA_TEXT = {
    "Ixx": "moment of inertia about body x",
    "Iyy": "moment of inertia about body y",
    "Izz": "moment of inertia about body z",
    "Ixy": "off-diagonal entry (x,y): minus the product of inertia",
    "Ixz": "off-diagonal entry (x,z): minus the product of inertia",
    "Iyz": "off-diagonal entry (y,z): minus the product of inertia",
}


def _variables() -> tuple[Var, ...]:
    parameters = []
    for f in fields(PayloadReleaseParameters):
        unit, text = _PARAMETER_TEXT[f.name]
        default = getattr(_DEFAULTS, f.name)
        if isinstance(default, bool):
            parameters.append(Var(f.name, "parameter", unit, text, default))
        else:
            tunable = f.name in _TUNABLE
            parameters.append(
                real(f.name, "parameter", unit, text, default, min=_MINIMUM.get(f.name), tunable=tunable)
            )
    outputs = [
        real(
            "mass",
            "output",
            "kg",
            "Total mass of the aircraft and its attached stores (Eq. 8)",
            _FIRST_PHASE.mass,
        )
    ]
    outputs += [
        real(
            name,
            "output",
            "kg.m2",
            f"Inertia matrix (Eq. 21) {text}, about the current CoM, body axes",
            getattr(_FIRST_PHASE, name),
        )
        for name, text in _INERTIA_TEXT.items()
    ]
    outputs += [
        Var("left_attached", "output", "1", "True while the left store (body +y) is attached", True),
        Var("right_attached", "output", "1", "True while the right store (body -y) is attached", True),
    ]
    outputs += [
        real(
            f"com_{axis}",
            "output",
            "m",
            f"Current CoM relative to the rotor-cross centre (the CoM with "
            f"both stores attached), body {axis}; 0 unless "
            f"from_geometry",
        )
        for axis in "xyz"
    ]
    return (*parameters, *outputs)


class PayloadReleaseModel(CoreModel):
    """The stores' release schedule as an FMU: the phase at each communication point.

    The release times are tunable: set between steps, a release time takes effect from the next
    step, as if it had been set from the start. That holds while the store is attached and the
    new time is after the current one (the phases so far depend on no release time still ahead),
    so any other change is refused: an error is logged and the next step is discarded. This is
    what lets a checkpointed flight continue with other release times without flying again
    (docs/checkpoints.md).
    """

    VARIABLES = _variables()
    DESCRIPTION = DESCRIPTION

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self._published: StorePhase | None = None
        self._now = 0.0  # the last communication point (FMU state)

    def make_core(self) -> Stores:
        return Stores(PayloadReleaseParameters(**self.parameter_values()))

    def publish_start(self, core: Stores) -> None:
        self._publish(core.at(self._start_time))

    def exit_initialization_mode(self) -> None:
        super().exit_initialization_mode()
        self._now = self._start_time
        self._refresh_on_set = True  # every later set is a release time's: `refresh_after_set` checks it

    def refresh_after_set(self) -> None:
        if self._core is None:
            super().refresh_after_set()
        else:
            self._retune()

    def _retune(self) -> None:
        """The schedule for the release times set between steps, or an error if it rewrites the past."""
        before = self._core.params
        try:
            core = self.make_core()
        except ValueError as error:
            self._fail(f"PayloadRelease at t = {self._now:.9g} s: {error}")
            return
        now_before, now_after = self._core.attached(self._now), core.attached(self._now)
        for i, name in enumerate(_TUNABLE):
            value = getattr(core.params, name)
            if value != getattr(before, name) and not (now_before[i] and now_after[i]):
                self._fail(
                    f"PayloadRelease: {name} = {value:.9g} s set at t = {self._now:.9g} s would change "
                    "the flight so far: only the release time of an attached store, to a time after "
                    "the current one, can change between steps"
                )
                return
        fixed = [
            n
            for n in self.parameter_values()
            if n not in _TUNABLE and getattr(core.params, n) != getattr(before, n)
        ]
        if fixed:
            self._fail(f"PayloadRelease: {', '.join(fixed)} cannot change after initialisation")
            return
        self._core = core

    def do_step(self, current_time: float, step_size: float) -> bool:
        self._now = current_time + step_size
        phase = self._core.at(self._now)
        if phase is not self._published:
            self._publish(phase)
        return True

    def _publish(self, phase: StorePhase) -> None:
        self._published = phase
        self.mass = phase.mass
        self.Ixx, self.Iyy, self.Izz = phase.Ixx, phase.Iyy, phase.Izz
        self.Ixy, self.Ixz, self.Iyz = phase.Ixy, phase.Ixz, phase.Iyz
        self.com_x, self.com_y, self.com_z = phase.com_x, phase.com_y, phase.com_z
        self.left_attached, self.right_attached = phase.left_attached, phase.right_attached


class PayloadRelease(PayloadReleaseModel, VtolSlave):
    """FMI 2.0, through pythonfmu (the FMI 3.0 PayloadRelease is built from PayloadReleaseModel too)."""
