"""Declarative description of one FMU interface variable.

Each wrapper lists its variables once, as a tuple of `Var`; registration with pythonfmu (FMI 2.0)
and pythonfmu3 (FMI 3.0), both modelDescriptions (units, ranges, descriptions) and the fast get/set
tables all derive from it.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from typing import Literal

Causality = Literal["parameter", "input", "output", "independent"]
Value = float | int | bool
TYPE_NAMES = ("Real", "Integer", "Boolean")  # FMI 2.0 and SSP 1.0 names; FMI 3.0: Float64, Int32, Boolean

# FMI 2.0 bounds are inclusive: "greater than zero" is declared as min = the smallest positive normal
# double (a subnormal one would be exact, but some XML readers refuse to parse it: strtod's ERANGE).
POSITIVE = sys.float_info.min


@dataclass(frozen=True)
class Var:
    """One scalar variable: name, causality, SI unit, description and start value.

    `start` fixes the type: a float makes a Real, an int an Integer, a bool a Boolean.
    Parameters are `fixed` unless `tunable`; non-Real outputs are `discrete` as FMI 2.0 requires.
    `independent` is FMI 3.0's time variable, which that standard requires and FMI 2.0 leaves implicit.
    """

    name: str
    causality: Causality
    unit: str
    description: str
    start: Value = 0.0
    min: float | None = None
    max: float | None = None
    tunable: bool = False

    @property
    def type_name(self) -> str:
        if isinstance(self.start, bool):
            return "Boolean"
        if isinstance(self.start, int):
            return "Integer"
        return "Real"

    @property
    def variability(self) -> str:
        if self.causality == "parameter":
            return "tunable" if self.tunable else "fixed"
        return "continuous" if self.type_name == "Real" else "discrete"

    def bounds(self) -> dict[str, str]:
        """The modelDescription's `min` and `max` attributes of this variable (those it has)."""
        return {
            name: _exact(value) for name, value in (("min", self.min), ("max", self.max)) if value is not None
        }


def _exact(value: float) -> str:
    """A bound as text that reads back as the same double (16 digits where they suffice)."""
    text = f"{value:.16g}"
    return text if float(text) == value else repr(float(value))


def real(name: str, causality: Causality, unit: str, description: str, start: float = 0.0, **kwargs) -> Var:
    """A Real variable; `start` is coerced to float so that `0` cannot make an Integer by accident."""
    return Var(name, causality, unit, description, float(start), **kwargs)
