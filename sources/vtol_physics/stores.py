"""The PayloadRelease core: mass, inertia and centre of mass in each store phase (Table 1, Eq. 21).

Two stores (missiles) hang under the wings, the left one at body +y (body x forward, y left, z up).
Each phase (both attached, one attached, none) has its mass (Eq. 8), its inertia matrix about its
own centre of mass (CoM) and its CoM offset from the rotor-cross centre, which is the CoM with
both stores attached. Inertia entries are those of the *matrix* as printed in Eq. 21, in the
Plant's order (Ixx, Iyy, Izz, Ixy, Ixz, Iyz); off-diagonal entries are minus the products of
inertia (-integral of x y dm).

Two modes (`from_geometry`):
- tabulated (default): the paper's model. Eq. 21 as published; the paper tabulates only the left
  store attached, the right store alone is its mirror image about the xz plane (Ixy and Iyz change
  sign). The tensors are about the CoM and the rotors are taken as symmetric about it, so the CoM
  offset is zero in every phase (the Plant's `com_*` inputs, connected in the SSP, get 0).
- computed: the parallel-axis theorem about the phase's CoM from the bare airframe's tensor and
  the stores' masses, positions and own inertia, and the CoM offset that geometry implies. The
  default geometry is the least-squares fit to all three tensors of Eq. 21 (docs/stores.md: how
  close it gets, why no geometry fits exactly, and what the CoM shift demands of the controller).

A store is released at the first communication point at or after its release time: `at(t)`
reports it gone when t_release <= t, to a relative 1e-9 (for t computed as n*h).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from .airframe import InertiaEntries, check_inertia

# Eq. 21, entries (Ixx, Iyy, Izz, Ixy, Ixz, Iyz) in kg m^2, about each phase's CoM, body axes
EQ21_BOTH: InertiaEntries = (12.5298, 1.6518, 14.0937, 0.0, 0.0855, 0.0)
EQ21_LEFT_ONLY: InertiaEntries = (10.4760, 1.4343, 11.8535, 0.3404, 0.0572, 0.1771)
EQ21_NONE: InertiaEntries = (8.3268, 1.2168, 9.5178, 0.0, 0.0288, 0.0)

RELEASE_TIME_TOLERANCE = 1e-9  # relative to max(1 s, |t|): absorbs rounding of t = n*h (even of t += h)


def mirrored(inertia: InertiaEntries) -> InertiaEntries:
    """The tensor of the mirror image about the body xz plane (y -> -y): Ixy and Iyz change sign."""
    ixx, iyy, izz, ixy, ixz, iyz = inertia
    return (ixx, iyy, izz, -ixy, ixz, -iyz)


def tabulated_inertia(left_attached: bool, right_attached: bool) -> InertiaEntries:
    """Eq. 21 for the phase, with the right-store-only phase as the mirror of the tabulated left one."""
    if left_attached and right_attached:
        return EQ21_BOTH
    if left_attached:
        return EQ21_LEFT_ONLY
    if right_attached:
        return mirrored(EQ21_LEFT_ONLY)
    return EQ21_NONE


@dataclass(frozen=True)
class PayloadReleaseParameters:
    """Release schedule, masses (Table 1) and the store geometry; the defaults are the FMU's.

    Geometry (computed mode and CoM outputs): the bare airframe's tensor about its own CoM; the left
    store's CoM relative to the bare airframe's CoM, body axes (the right store at y -> -y); each
    store's own moments of inertia about its CoM, body axes. Defaults: docs/stores.md (the fit).
    """

    t_release_right: float = 200.0  # s, right store leaves (past the stop time: never)
    t_release_left: float = 200.0  # s, left store leaves
    m_uav: float = 32.47  # kg, aircraft without stores (Table 1)
    m_missile_left: float = 4.0  # kg (Table 1)
    m_missile_right: float = 4.0  # kg (Table 1)
    from_geometry: bool = False  # False: the paper's model (Eq. 21, CoM offset 0); True: computed
    bare_Ixx: float = 8.4257  # kg m^2, bare airframe about its CoM
    bare_Iyy: float = 1.2035
    bare_Izz: float = 9.6176
    bare_Ixz: float = 0.0831  # matrix entry (-product of inertia); Ixy = Iyz = 0 by symmetry
    store_x: float = -0.1325  # m, left store CoM: aft of the bare CoM
    store_y: float = 0.7166  # m, outboard (left)
    store_z: float = -0.0609  # m, below
    store_Ixx: float = 0.0306  # kg m^2, each store about its own CoM (a body of revolution along x)
    store_Iyy: float = 0.1634
    store_Izz: float = 0.1634

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name.startswith("t_release"):
                if math.isnan(value):
                    raise ValueError(f"PayloadRelease parameter {f.name} must be a time in s, got NaN")
            elif f.name != "from_geometry" and not math.isfinite(value):
                raise ValueError(f"PayloadRelease parameter {f.name} must be finite, got {value!r}")
        if self.m_uav <= 0.0:
            raise ValueError(f"PayloadRelease parameter m_uav must be > 0 kg, got {self.m_uav!r}")
        for name in ("m_missile_left", "m_missile_right"):
            if getattr(self, name) < 0.0:
                raise ValueError(
                    f"PayloadRelease parameter {name} must be >= 0 kg, got {getattr(self, name)!r}"
                )
        _check_named_inertia("bare", (self.bare_Ixx, self.bare_Iyy, self.bare_Izz, 0.0, self.bare_Ixz, 0.0))
        own = (self.store_Ixx, self.store_Iyy, self.store_Izz)
        if min(own) < 0.0 or 2.0 * max(own) > sum(own) * (1.0 + 1e-9):
            raise ValueError(
                f"PayloadRelease store inertia (store_Ixx, store_Iyy, store_Izz) = {own!r} is not "
                "physical: moments must be >= 0 and none may exceed the sum of the other two"
            )


def _check_named_inertia(prefix: str, inertia: InertiaEntries) -> None:
    try:
        check_inertia(inertia)
    except ValueError as error:
        raise ValueError(f"PayloadRelease parameters {prefix}_I..: {error}") from None


@dataclass(frozen=True, slots=True)
class StorePhase:
    """Which stores are attached, and then: mass [kg], inertia matrix entries [kg m^2] about the CoM
    (Eq. 21 convention, body axes) and the CoM offset from the rotor-cross centre [m, body axes]."""

    left_attached: bool
    right_attached: bool
    mass: float
    Ixx: float
    Iyy: float
    Izz: float
    Ixy: float
    Ixz: float
    Iyz: float
    com_x: float
    com_y: float
    com_z: float

    @property
    def inertia(self) -> InertiaEntries:
        return (self.Ixx, self.Iyy, self.Izz, self.Ixy, self.Ixz, self.Iyz)


Vector3 = tuple[float, float, float]
_Part = tuple[float, Vector3, InertiaEntries]  # mass, CoM position, own inertia about that CoM


def _parts(params: PayloadReleaseParameters, left_attached: bool, right_attached: bool) -> list[_Part]:
    own = (params.store_Ixx, params.store_Iyy, params.store_Izz, 0.0, 0.0, 0.0)
    parts: list[_Part] = [
        (
            params.m_uav,
            (0.0, 0.0, 0.0),
            (params.bare_Ixx, params.bare_Iyy, params.bare_Izz, 0.0, params.bare_Ixz, 0.0),
        )
    ]
    if left_attached:
        parts.append((params.m_missile_left, (params.store_x, params.store_y, params.store_z), own))
    if right_attached:
        parts.append(
            (params.m_missile_right, (params.store_x, -params.store_y, params.store_z), mirrored(own))
        )
    return parts


def centre_of_mass(parts: list[_Part]) -> Vector3:
    """Mass-weighted mean position of the parts."""
    total = sum(m for m, _, _ in parts)
    return tuple(sum(m * r[i] for m, r, _ in parts) / total for i in range(3))  # type: ignore[return-value]


def parallel_axis_inertia(parts: list[_Part], about: Vector3) -> InertiaEntries:
    """Inertia matrix entries of the parts about the point `about`: sum of I_k + m_k (|d|^2 E - d d^T)."""
    ixx = iyy = izz = ixy = ixz = iyz = 0.0
    for m, r, (jxx, jyy, jzz, jxy, jxz, jyz) in parts:
        dx, dy, dz = r[0] - about[0], r[1] - about[1], r[2] - about[2]
        ixx += jxx + m * (dy * dy + dz * dz)
        iyy += jyy + m * (dx * dx + dz * dz)
        izz += jzz + m * (dx * dx + dy * dy)
        ixy += jxy - m * dx * dy
        ixz += jxz - m * dx * dz
        iyz += jyz - m * dy * dz
    return (ixx, iyy, izz, ixy, ixz, iyz)


def store_phase(params: PayloadReleaseParameters, left_attached: bool, right_attached: bool) -> StorePhase:
    """Mass, inertia and CoM offset of a phase: the paper's model, or from the geometry
    (per `params.from_geometry`)."""
    parts = _parts(params, left_attached, right_attached)
    mass = sum(m for m, _, _ in parts)
    if not params.from_geometry:
        return StorePhase(
            left_attached,
            right_attached,
            mass,
            *tabulated_inertia(left_attached, right_attached),
            0.0,
            0.0,
            0.0,
        )
    com = centre_of_mass(parts)
    reference = centre_of_mass(_parts(params, True, True))
    return StorePhase(
        left_attached,
        right_attached,
        mass,
        *parallel_axis_inertia(parts, com),
        com[0] - reference[0],
        com[1] - reference[1],
        com[2] - reference[2],
    )


class Stores:
    """The release schedule: which stores are attached at a time, and that phase's mass properties."""

    def __init__(self, params: PayloadReleaseParameters = PayloadReleaseParameters()) -> None:
        self.params = params
        self._phases = {
            (left, right): store_phase(params, left, right)
            for left in (True, False)
            for right in (True, False)
        }

    def attached(self, t: float) -> tuple[bool, bool]:
        """(left, right) attached at time t: a store is gone once t >= its release time."""
        slack = RELEASE_TIME_TOLERANCE * max(1.0, abs(t))
        return self.params.t_release_left > t + slack, self.params.t_release_right > t + slack

    def at(self, t: float) -> StorePhase:
        """The phase at time t."""
        return self._phases[self.attached(t)]

    def phase(self, left_attached: bool, right_attached: bool) -> StorePhase:
        """A phase by its attached stores, whatever the schedule."""
        return self._phases[(left_attached, right_attached)]
