"""SI units used by the vtol-cosim FMUs, as BaseUnit exponents (the same in FMI 2.0 and 3.0)."""

from __future__ import annotations

from collections.abc import Iterable

from .variables import Var

# unit name -> exponents of the SI base units (FMI 2.0 BaseUnit attributes)
UNITS: dict[str, dict[str, int]] = {
    "1": {},
    "s": {"s": 1},
    "m": {"m": 1},
    "m2": {"m": 2},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1},
    "rad/s2": {"rad": 1, "s": -2},
    "kg": {"kg": 1},
    "kg/m3": {"kg": 1, "m": -3},
    "kg.m2": {"kg": 1, "m": 2},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    # rotor constants of Table 1: thrust = k_lift * omega^2, reaction torque = k_drag * omega^2
    "N.s2/rad2": {"kg": 1, "m": 1, "rad": -2},
    "N.m.s2/rad2": {"kg": 1, "m": 2, "rad": -2},
    # controller gains: the derivation of their units is in docs/controller-gains.md
    "N/m": {"kg": 1, "s": -2},
    "N/(m.s)": {"kg": 1, "s": -3},
    "N.s/m": {"kg": 1, "s": -1},
    "N.m/rad": {"kg": 1, "m": 2, "s": -2, "rad": -1},
    "N.m/(rad.s)": {"kg": 1, "m": 2, "s": -3, "rad": -1},
    "N.m.s/rad": {"kg": 1, "m": 2, "s": -1, "rad": -1},
    "1/s": {"s": -1},
    "1/s2": {"s": -2},
    "1/s3": {"s": -3},
    "rad/m": {"rad": 1, "m": -1},
}


def units_of(variables: Iterable[Var], owner: str) -> list[str]:
    """The units the Real variables use, sorted; ValueError naming `owner` if one is not in UNITS."""
    used = sorted({v.unit for v in variables if v.type_name == "Real"})
    unknown = [u for u in used if u not in UNITS]
    if unknown:
        raise ValueError(f"{owner}: units {unknown} missing from vtol_fmi.units.UNITS")
    return used
